/*
 * bench_main.c -- time the generated step: bench [steps] prints the mean time per mlv_step in ns.
 *
 * The measurement varies every step (so nothing can be hoisted out of the loop) and the outputs are
 * accumulated into a checksum that is printed. Run under valgrind --tool=callgrind for an instruction
 * count that does not depend on the machine's load.
 */
#define _POSIX_C_SOURCE 200809L

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "maglev_controller.h"

int main(int argc, char **argv) {
  mlv_controller ctrl;
  mlv_output out;
  struct timespec t0, t1;
  long steps = argc > 1 ? strtol(argv[1], NULL, 10) : 100000L, k;
  double sum = 0.0, dt;
  int i;
  if (steps <= 0) {
    fprintf(stderr, "bench: steps must be a positive integer\n");
    return 2;
  }
  if (mlv_init(&ctrl) != 0) return 1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (k = 0; k < steps; k++) {
    mlv_real p[3], q[4];
    const mlv_real s = (mlv_real)((k % 1000) - 500) * (mlv_real)1e-6; /* zero mean: no wind-up */
    p[0] = s;
    p[1] = -s;
    p[2] = (mlv_real)0.5 * s;
    q[0] = 1;
    q[1] = s;
    q[2] = (mlv_real)0.5 * s;
    q[3] = -s;
    mlv_step(&ctrl, p, q, NULL, (mlv_real)k / (mlv_real)MLV_RATE_HZ, &out);
    for (i = 0; i < 6; i++) sum += (double)out.currents[i];
  }
  clock_gettime(CLOCK_MONOTONIC, &t1);
  dt = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
  printf("%.3f ns/step checksum %.17g steps %ld faults %lu\n", 1e9 * dt / (double)steps, sum, steps,
         mlv_faults(&ctrl));
  return 0;
}
