/*
 * maglev_controller.c -- C API of the generated maglev controller step (see maglev_controller.h).
 */
#include "maglev_controller.h"

#include <string.h>

static const mlv_real mlv_initial_state[MLV_N_STATE] = MLV_INITIAL_STATE;

size_t mlv_controller_size(void) { return sizeof(mlv_controller); }

size_t mlv_output_size(void) { return sizeof(mlv_output); }

int mlv_init(mlv_controller *c) {
  casadi_int n_arg = 0, n_res = 0, n_iw = 0, n_w = 0;
  if (c == NULL) return MLV_ERR_NULL;
  /* The arrays are sized from the generated header; check against the generated work function. */
  if (maglev_step_work(&n_arg, &n_res, &n_iw, &n_w) != 0) return MLV_ERR_WORK;
  if (n_arg > MLV_ALLOC(maglev_step_SZ_ARG) || n_res > MLV_ALLOC(maglev_step_SZ_RES) ||
      n_iw > MLV_ALLOC(maglev_step_SZ_IW) || n_w > MLV_ALLOC(maglev_step_SZ_W)) {
    return MLV_ERR_WORK;
  }
  memset(c, 0, sizeof(*c));
  mlv_reset(c);
  return 0;
}

void mlv_reset(mlv_controller *c) {
  if (c == NULL) return;
  memcpy(c->state, mlv_initial_state, sizeof(c->state));
  memset(c->wrench_cmd, 0, sizeof(c->wrench_cmd));
  c->n_steps = 0;
  c->n_faults = 0;
}

int mlv_step(mlv_controller *c, const mlv_real position[3], const mlv_real attitude[4],
             const mlv_real wrench_prev[6], mlv_real t, mlv_output *out) {
  int fault;
  if (c == NULL || out == NULL || position == NULL || attitude == NULL) return MLV_ERR_NULL;
  c->arg[0] = c->state;
  c->arg[1] = position;
  c->arg[2] = attitude;
  c->arg[3] = wrench_prev != NULL ? wrench_prev : c->wrench_cmd;
  c->arg[4] = &t;
  c->res[0] = out->wrench;
  c->res[1] = out->currents;
  c->res[2] = c->state_next;
  c->res[3] = out->signals;
  c->res[4] = &c->fault_r;
  c->res[5] = &c->saturated_r;
  if (maglev_step(c->arg, c->res, c->iw, c->w, 0) != 0) {
    memset(out, 0, sizeof(*out));
    out->fault = MLV_FAULT_INTERNAL;
    c->n_faults++;
    c->n_steps++;
    return out->fault;
  }
  /* The step writes state_next, never the state it reads: copy only now. */
  memcpy(c->state, c->state_next, sizeof(c->state));
  memcpy(c->wrench_cmd, out->wrench, sizeof(c->wrench_cmd));
  fault = (int)c->fault_r;
  out->fault = fault;
  out->saturated = c->saturated_r != 0;
  c->n_steps++;
  if (fault != 0) c->n_faults++;
  return fault;
}

void mlv_get_state(const mlv_controller *c, mlv_real *state) {
  if (c != NULL && state != NULL) memcpy(state, c->state, sizeof(c->state));
}

void mlv_set_state(mlv_controller *c, const mlv_real *state) {
  if (c != NULL && state != NULL) memcpy(c->state, state, sizeof(c->state));
}

unsigned long mlv_steps(const mlv_controller *c) { return c != NULL ? c->n_steps : 0UL; }

unsigned long mlv_faults(const mlv_controller *c) { return c != NULL ? c->n_faults : 0UL; }
