"""Compiled inner loops of the torque atlas: RK4 of the scaled system and the axis return map, in C.

The atlas spends most of its time in fixed-step RK4 of the switched scaled error system
(:func:`workbench.studies.atlas.simulation.rk4_step`) over batches of up to 10,000 states, and in loops of
one to two dozen states (the runaway re-run, the axis return map, the monodromy), where numpy's per-call
overhead dominates. The C functions here do exactly the same floating-point operations in the same order as
the numpy code (no fused multiply-add: ``-ffp-contract=off``; no reassociation: no ``-ffast-math``), so
they return bit-for-bit the numpy results (``tests/test_torque_atlas.py`` checks this); the columns of a
batch are processed in blocks so that the compiler vectorises across states.

The library is built once with the system C compiler into the cache directory of
:mod:`workbench.core.compiled` (named by the hash of source, flags and compiler), written atomically, and
loaded with :mod:`ctypes`. Without a compiler :func:`library` returns None and the callers use numpy.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from workbench.core.compiled import cache_dir

__all__ = ["axis_return_map", "library", "physical_rk4_batch", "rk4_batch"]

log = logging.getLogger(__name__)

#: ``-ffp-contract=off`` keeps every product and sum separately rounded, as numpy does.
_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-fast-math", "-fPIC", "-shared")

_SOURCE = r"""
#include <math.h>
#include <stddef.h>

#define BLK 32

/* Rates of the switched scaled system at nb states (rows of length BLK): the operations and their order
   are those of workbench.studies.atlas.simulation._rhs. */
static void rhs(const double *x, double *o, long nb, double r, double rs, double nr, const double *om) {
    for (long j = 0; j < nb; j++) {
        double m0 = x[0 * BLK + j], m1 = x[1 * BLK + j], m2 = x[2 * BLK + j];
        double e0 = x[3 * BLK + j];
        double ex = x[4 * BLK + j], ey = x[5 * BLK + j], ez = x[6 * BLK + j];
        double s = (e0 >= 0.0) ? 1.0 : -1.0;
        double esx = ex * s, esy = ey * s, esz = ez * s;
        double ux = m0 - esx, uy = m1 - esy, uz = m2 - esz;
        o[0 * BLK + j] = nr * esx;
        o[1 * BLK + j] = nr * esy;
        o[2 * BLK + j] = nr * esz + rs;
        o[3 * BLK + j] = -((ex * ux + ey * uy) + ez * uz);
        double c0 = ey * uz - ez * uy;
        double c1 = ez * ux - ex * uz;
        double c2 = ex * uy - ey * ux;
        double d0 = e0 * ux + c0, d1 = e0 * uy + c1, d2 = e0 * uz + c2;
        if (om) {
            d0 = d0 - (ey * om[2] - ez * om[1]);
            d1 = d1 - (ez * om[0] - ex * om[2]);
            d2 = d2 - (ex * om[1] - ey * om[0]);
        }
        o[4 * BLK + j] = d0;
        o[5 * BLK + j] = d1;
        o[6 * BLK + j] = d2;
    }
}

/* steps RK4 steps of the columns of X (7 rows of length n, row-major), as rk4_step; with renorm the
   quaternion is divided by its norm after every step, as X[3:7] /= np.linalg.norm(X[3:7], axis=0). */
void atlas_rk4(double *X, long n, long steps, double r, double sigma, double dt, const double *om,
               long renorm) {
    double x[7 * BLK], t[7 * BLK], k1[7 * BLK], k2[7 * BLK], k3[7 * BLK], k4[7 * BLK];
    const double hdt = 0.5 * dt, sdt = dt / 6.0, rs = r * sigma, nr = -r;
    for (long j0 = 0; j0 < n; j0 += BLK) {
        long nb = (n - j0 < BLK) ? n - j0 : BLK;
        for (int c = 0; c < 7; c++)
            for (long j = 0; j < nb; j++) x[c * BLK + j] = X[c * n + j0 + j];
        for (long k = 0; k < steps; k++) {
            rhs(x, k1, nb, r, rs, nr, om);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) t[c * BLK + j] = x[c * BLK + j] + hdt * k1[c * BLK + j];
            rhs(t, k2, nb, r, rs, nr, om);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) t[c * BLK + j] = x[c * BLK + j] + hdt * k2[c * BLK + j];
            rhs(t, k3, nb, r, rs, nr, om);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) t[c * BLK + j] = x[c * BLK + j] + dt * k3[c * BLK + j];
            rhs(t, k4, nb, r, rs, nr, om);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) {
                    long i = c * BLK + j;
                    x[i] = x[i] + sdt * (((k1[i] + 2.0 * k2[i]) + 2.0 * k3[i]) + k4[i]);
                }
            if (renorm) {
                for (long j = 0; j < nb; j++) {
                    double a = x[3 * BLK + j], b = x[4 * BLK + j], c = x[5 * BLK + j], d = x[6 * BLK + j];
                    double nrm = sqrt(((a * a + b * b) + c * c) + d * d);
                    x[3 * BLK + j] = a / nrm;
                    x[4 * BLK + j] = b / nrm;
                    x[5 * BLK + j] = c / nrm;
                    x[6 * BLK + j] = d / nrm;
                }
            }
        }
        for (int c = 0; c < 7; c++)
            for (long j = 0; j < nb; j++) X[c * n + j0 + j] = x[c * BLK + j];
    }
}

/* Rates of the physical derived system with a general inertia, as
   workbench.studies.atlas.side_studies._physical_rhs; the products Jinv @ v are the fused chains
   fma(J[i][2], v2, fma(J[i][1], v1, J[i][0] v0)) that numpy's matmul (OpenBLAS dgemm) computes for two or
   more columns. */
static void phys_rhs(const double *x, double *o, long nb, const double *Ji, double hkp, double kv,
                     const double *tau) {
    for (long j = 0; j < nb; j++) {
        double mu0 = x[0 * BLK + j], mu1 = x[1 * BLK + j], mu2 = x[2 * BLK + j];
        double e0 = x[3 * BLK + j];
        double ex = x[4 * BLK + j], ey = x[5 * BLK + j], ez = x[6 * BLK + j];
        double s = (e0 >= 0.0) ? 1.0 : -1.0;
        double esx = ex * s, esy = ey * s, esz = ez * s;
        double v0 = mu0 - kv * esx, v1 = mu1 - kv * esy, v2 = mu2 - kv * esz;
        double w0 = fma(Ji[2], v2, fma(Ji[1], v1, Ji[0] * v0));
        double w1 = fma(Ji[5], v2, fma(Ji[4], v1, Ji[3] * v0));
        double w2 = fma(Ji[8], v2, fma(Ji[7], v1, Ji[6] * v0));
        double g0 = fma(Ji[2], esz, fma(Ji[1], esy, Ji[0] * esx));
        double g1 = fma(Ji[5], esz, fma(Ji[4], esy, Ji[3] * esx));
        double g2 = fma(Ji[8], esz, fma(Ji[7], esy, Ji[6] * esx));
        o[0 * BLK + j] = tau[0] - hkp * g0;
        o[1 * BLK + j] = tau[1] - hkp * g1;
        o[2 * BLK + j] = tau[2] - hkp * g2;
        o[3 * BLK + j] = -0.5 * ((ex * w0 + ey * w1) + ez * w2);
        double c0 = ey * w2 - ez * w1;
        double c1 = ez * w0 - ex * w2;
        double c2 = ex * w1 - ey * w0;
        o[4 * BLK + j] = 0.5 * (e0 * w0 + c0);
        o[5 * BLK + j] = 0.5 * (e0 * w1 + c1);
        o[6 * BLK + j] = 0.5 * (e0 * w2 + c2);
    }
}

/* steps RK4 steps of the physical system (states (mu, e0, e), SI), as general_inertia_study's loop. */
void atlas_physical_rk4(double *X, long n, long steps, const double *Ji, double kp, double kv,
                        const double *tau, double h) {
    double x[7 * BLK], t[7 * BLK], k1[7 * BLK], k2[7 * BLK], k3[7 * BLK], k4[7 * BLK];
    const double hh = 0.5 * h, sh = h / 6.0, hkp = 0.5 * kp;
    for (long j0 = 0; j0 < n; j0 += BLK) {
        long nb = (n - j0 < BLK) ? n - j0 : BLK;
        for (int c = 0; c < 7; c++)
            for (long j = 0; j < nb; j++) x[c * BLK + j] = X[c * n + j0 + j];
        for (long k = 0; k < steps; k++) {
            phys_rhs(x, k1, nb, Ji, hkp, kv, tau);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) t[c * BLK + j] = x[c * BLK + j] + hh * k1[c * BLK + j];
            phys_rhs(t, k2, nb, Ji, hkp, kv, tau);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) t[c * BLK + j] = x[c * BLK + j] + hh * k2[c * BLK + j];
            phys_rhs(t, k3, nb, Ji, hkp, kv, tau);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) t[c * BLK + j] = x[c * BLK + j] + h * k3[c * BLK + j];
            phys_rhs(t, k4, nb, Ji, hkp, kv, tau);
            for (int c = 0; c < 7; c++)
                for (long j = 0; j < nb; j++) {
                    long i = c * BLK + j;
                    x[i] = x[i] + sh * (((k1[i] + 2.0 * k2[i]) + 2.0 * k3[i]) + k4[i]);
                }
        }
        for (int c = 0; c < 7; c++)
            for (long j = 0; j < nb; j++) X[c * n + j0 + j] = x[c * BLK + j];
    }
}

/* The axis rate of workbench.studies.atlas.runaway._poincare_axis. */
static void axis_rate(double ph, double q, double r, double sigma, double *a, double *b) {
    double h = ph / 2.0;
    double g = sin(h) * ((cos(h) >= 0.0) ? 1.0 : -1.0);
    *a = 2.0 * (q - g);
    *b = r * (sigma - g);
}

/* Return map (phi = -pi -> pi) of each p, as _poincare_axis: NaN where the rotation stops or after
   max_iter steps. */
void atlas_axis_return(const double *p, long n, double r, double sigma, double dt, double phi0, double pi,
                       long max_iter, double *p_out, double *t_out) {
    const double h2 = dt / 2.0, h6 = dt / 6.0;
    for (long j = 0; j < n; j++) {
        double phi = phi0, pp = p[j], t = 0.0;
        p_out[j] = NAN;
        t_out[j] = NAN;
        for (long it = 0; it < max_iter; it++) {
            double a1, b1, a2, b2, a3, b3, a4, b4;
            axis_rate(phi, pp, r, sigma, &a1, &b1);
            axis_rate(phi + h2 * a1, pp + h2 * b1, r, sigma, &a2, &b2);
            axis_rate(phi + h2 * a2, pp + h2 * b2, r, sigma, &a3, &b3);
            axis_rate(phi + dt * a3, pp + dt * b3, r, sigma, &a4, &b4);
            double dphi = h6 * (((a1 + 2.0 * a2) + 2.0 * a3) + a4);
            double dp = h6 * (((b1 + 2.0 * b2) + 2.0 * b3) + b4);
            if (dphi <= 0.0) break;
            if (phi + dphi >= pi) {
                double frac = (pi - phi) / dphi;
                p_out[j] = pp + frac * dp;
                t_out[j] = t + frac * dt;
                break;
            }
            phi = phi + dphi;
            pp = pp + dp;
            t = t + dt;
        }
    }
}
"""

_LIB: ctypes.CDLL | None = None
_TRIED = False


def _compiler() -> str | None:
    for cand in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


def _build(cc: str) -> Path:
    key = hashlib.sha256(
        "|".join((_SOURCE, *_FLAGS, cc, platform.machine(), platform.node())).encode()
    ).hexdigest()[:24]
    root = cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    lib = root / f"atlas_kernels_{key}.so"
    if lib.exists():
        return lib
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        src = Path(tmp) / "atlas_kernels.c"
        src.write_text(_SOURCE)
        out = Path(tmp) / lib.name
        cmd = [cc, *_FLAGS, str(src), "-o", str(out), "-lm"]
        log.info("compiling the atlas kernels: %s", " ".join(cmd))
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise RuntimeError(f"compiling the atlas kernels failed ({' '.join(cmd)}):\n{res.stderr}")
        os.replace(out, lib)
    return lib


def library() -> ctypes.CDLL | None:
    """The loaded kernel library (built on first use), or None without a C compiler or on a build error.

    ``MAGLEV_ATLAS_NUMPY=1`` forces the numpy code paths (for comparisons).
    """
    global _LIB, _TRIED
    if _TRIED:
        return _LIB
    _TRIED = True
    if os.environ.get("MAGLEV_ATLAS_NUMPY") == "1":
        return None
    cc = _compiler()
    if cc is None:
        log.info("no C compiler: the atlas uses its numpy RK4")
        return None
    try:
        lib = ctypes.CDLL(str(_build(cc)))
    except (RuntimeError, OSError) as exc:
        log.warning("atlas kernels unavailable, using numpy: %s", exc)
        return None
    dp = ctypes.POINTER(ctypes.c_double)
    lib.atlas_rk4.argtypes = [
        dp,
        ctypes.c_long,
        ctypes.c_long,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        dp,
        ctypes.c_long,
    ]
    lib.atlas_rk4.restype = None
    lib.atlas_axis_return.argtypes = [
        dp,
        ctypes.c_long,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_long,
        dp,
        dp,
    ]
    lib.atlas_axis_return.restype = None
    lib.atlas_physical_rk4.argtypes = [
        dp,
        ctypes.c_long,
        ctypes.c_long,
        dp,
        ctypes.c_double,
        ctypes.c_double,
        dp,
        ctypes.c_double,
    ]
    lib.atlas_physical_rk4.restype = None
    _LIB = lib
    return lib


def _ptr(a: np.ndarray) -> ctypes._Pointer[ctypes.c_double]:
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def rk4_batch(
    X: np.ndarray,
    r: float,
    sigma: float,
    dt: float,
    steps: int,
    omega: np.ndarray | None = None,
    renormalise: bool = False,
) -> np.ndarray | None:
    """``steps`` RK4 steps of the columns of ``X`` (``(7, n)``), as repeated
    :func:`~workbench.studies.atlas.simulation.rk4_step`; None without the library.

    With ``renormalise`` the quaternion rows are divided by their norm after every step. Returns a new
    array (``X`` is not modified).
    """
    lib = library()
    if lib is None:
        return None
    out = np.array(X, dtype=np.float64, order="C", copy=True)
    if out.ndim != 2 or out.shape[0] != 7:
        raise ValueError(f"rk4_batch: X must be (7, n), got {out.shape}")
    om = None if omega is None else np.ascontiguousarray(omega, dtype=np.float64).reshape(3)
    lib.atlas_rk4(
        _ptr(out),
        out.shape[1],
        int(steps),
        float(r),
        float(sigma),
        float(dt),
        None if om is None else _ptr(om),
        1 if renormalise else 0,
    )
    return out


def axis_return_map(
    p: np.ndarray, r: float, sigma: float, dt: float, phi0: float, max_iter: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Return map of the axis dynamics for each ``p`` (the loop of
    :func:`~workbench.studies.atlas.runaway._poincare_axis`), or None without the library."""
    lib = library()
    if lib is None:
        return None
    pp = np.ascontiguousarray(p, dtype=np.float64)
    p_out = np.empty_like(pp)
    t_out = np.empty_like(pp)
    lib.atlas_axis_return(
        _ptr(pp),
        len(pp),
        float(r),
        float(sigma),
        float(dt),
        float(phi0),
        np.pi,
        int(max_iter),
        _ptr(p_out),
        _ptr(t_out),
    )
    return p_out, t_out


def physical_rk4_batch(
    X: np.ndarray, Jinv: np.ndarray, kp: float, kv: float, tau: np.ndarray, h: float, steps: int
) -> np.ndarray | None:
    """``steps`` RK4 steps of the physical derived system with inertia ``J`` (``Jinv = J^-1``, SI) for the
    columns of ``X`` (``(7, n)``, ``n >= 2``: numpy's matmul is a fused chain only then), as the sampled
    simulation of :func:`~workbench.studies.atlas.side_studies.general_inertia_study`; None without the
    library."""
    lib = library()
    if lib is None:
        return None
    out = np.array(X, dtype=np.float64, order="C", copy=True)
    if out.ndim != 2 or out.shape[0] != 7 or out.shape[1] < 2:
        raise ValueError(f"physical_rk4_batch: X must be (7, n >= 2), got {out.shape}")
    ji = np.ascontiguousarray(Jinv, dtype=np.float64).reshape(9)
    ta = np.ascontiguousarray(tau, dtype=np.float64).reshape(3)
    lib.atlas_physical_rk4(
        _ptr(out), out.shape[1], int(steps), _ptr(ji), float(kp), float(kv), _ptr(ta), float(h)
    )
    return out
