"""Error systems of the force and torque estimators, derived symbolically from plant and observer.

Thesis Chapters 3 and 4. Each error system is *derived*: the plant and the observer are written as one
composed ODE in CasADi, the error map (e.g. ``x_err = p - x_hat`` or ``e = q (x) conj(q_hat)``) is
differentiated along it by the chain rule (:func:`casadi.jtimes`), and the observer state is eliminated in
favour of the error state (``x_hat = p - x_err``, ``q_hat = conj(e) (x) q``, ``h_hat = h - mu``). The
elimination is checked, not assumed: the result is evaluated at several random plant states and must not
depend on them (:func:`_eliminate`). The printed forms are built separately
(:func:`printed_torque_error_system_3d`) and :func:`compare_error_systems` reports, in words and as an
expression, every term in which derivation and page differ.

Error quaternion (fixed once, here and in :mod:`workbench.estimation.observers`)
--------------------------------------------------------------------
``e = (e0, e) = q (x) conj(q_hat)``: the attitude of the body relative to the observer frame, applied on the
left, so its vector part is in **inertial** coordinates (the observer (3.28) lives in the inertial frame, with
angular momentum ``h = J_I omega``, ``J_I = R(q) J_c R(q)^T``). With ``mu = h - h_hat`` and the observer's
frame angular velocity ``w_obs = omega_hat + kv J_I^-1 e sgn(e0)`` the derived error system is::

    mu' = tau_env - (kp/2) J^-1 e sgn(e0)
    e0' = -1/2 e^T J^-1 (mu - kv e sgn(e0))
    e'  =  1/2 [e0 I + [e x]] J^-1 (mu - kv e sgn(e0)) - e x omega

``omega`` is the body's own inertial angular velocity and ``J = J_I`` at the instant (neither plant nor
observer differentiates ``J_I``, so the formula is exact at each instant; ``J`` is constant only while the
body is at rest). The printed (3.29) has ``[e0 I - [e x]]`` and no ``e x omega``: together the two
differences are exactly ``w_obs x e``, so the page is exact only when the observer frame's angular velocity
is parallel to ``e`` (e.g. zero).

``sgn(x) = 1`` for ``x >= 0`` and ``-1`` otherwise (the thesis's footnote in 4.3.2). Every torque system has a
``hemisphere=True`` variant with ``sgn(e0) = +1``, whose right-hand side is polynomial in the state (for
sum-of-squares work on ``e0 > 0``).

Arguments may be numbers or CasADi ``SX`` symbols (so proofs can keep gains symbolic); numeric gains must be
positive and finite, numeric inertias symmetric positive definite.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from workbench.core.tolerances import ERROR_SYSTEM_IDENTITY_REL, INERTIA_PD_MIN
from workbench.model.quaternion import kinematics_inertial, quat_conjugate, quat_multiply, skew
from workbench.model.rigid_body import inv3

if TYPE_CHECKING:  # python-control (with scipy.signal and matplotlib) costs ~3 s of CPU to import: on use
    import control

__all__ = [
    "Difference",
    "ErrorSystem",
    "compare_error_systems",
    "force_error_system",
    "force_estimator_transfer",
    "linearise",
    "printed_torque_error_system_3d",
    "sgn",
    "small_angle_poles",
    "stationary_residual",
    "torque_error_system_1d",
    "torque_error_system_3d",
    "torque_error_system_3d_hemisphere",
]

log = logging.getLogger(__name__)

#: Seed of the random evaluation points used to check symbolic identities numerically.
_IDENTITY_SEED = 3_291_993
#: Number of random evaluation points per identity check.
_IDENTITY_POINTS = 12

TORQUE_STATE_NAMES = ("mu_x", "mu_y", "mu_z", "e0", "e_x", "e_y", "e_z")


@dataclass(frozen=True, eq=False)
class ErrorSystem:
    """An autonomous (or parameterised) error ODE ``states' = f(states; params)``.

    Attributes
    ----------
    states : casadi.SX
        Column of state symbols.
    state_names : tuple of str
        One name per state.
    f : casadi.SX
        Right-hand side, same shape as ``states``.
    params : dict
        Parameter name to its value: a float, a numeric array, or an ``SX`` expression (symbolic
        parameters appear as free symbols in ``f``).
    equilibrium : dict or callable
        State name to its equilibrium value (``SX`` or float) for the principal branch; see ``description``.
    description : str
        What the system is, how it was derived, the units, and the equation numbers it corresponds to.
    aux : dict
        Named sub-expressions used to explain differences (e.g. ``"w_rel" = J^-1 (mu - kv e sgn e0)``).
    """

    states: ca.SX
    state_names: tuple[str, ...]
    f: ca.SX
    params: dict[str, Any]
    equilibrium: dict[str, Any] | Callable[..., Any]
    description: str
    aux: Mapping[str, Any] = field(default_factory=dict)

    def symbols(self) -> list[ca.SX]:
        """Free symbols of ``f`` that are not states (the symbolic parameters), in a stable order."""
        free = ca.symvar(self.f)
        state_ids = {s.__hash__() for s in ca.symvar(self.states)}
        return [s for s in free if s.__hash__() not in state_ids]

    def function(self) -> ca.Function:
        """``f`` as a :class:`casadi.Function` ``(x, p) -> xdot`` with ``p`` the symbolic parameters."""
        p = ca.vertcat(*self.symbols()) if self.symbols() else ca.SX(0, 1)
        return ca.Function("error_system", [self.states, p], [self.f], ["x", "p"], ["xdot"])

    def equilibrium_vector(self) -> ca.SX:
        """The equilibrium as a column in state order (only for a dict equilibrium)."""
        if callable(self.equilibrium):
            raise TypeError("equilibrium is a callable; call it")
        return ca.vertcat(*[ca.SX(self.equilibrium[n]) for n in self.state_names])


@dataclass(frozen=True, eq=False)
class Difference:
    """One term in which a derived error system differs from a printed one.

    Attributes
    ----------
    state : str
        The state whose rate differs (e.g. ``"e_x"``).
    term : str
        Short label of the term (``"frame_rotation"``, ``"cross_sign"``, ``"unexplained"``, ...).
    words : str
        Plain-language explanation.
    expression : casadi.SX
        The term, derived minus printed, as an expression in the derived system's symbols.
    """

    state: str
    term: str
    words: str
    expression: ca.SX

    def __str__(self) -> str:
        return f"{self.state}: {self.term}: {self.words}; derived - printed = {self.expression}"


# ----------------------------------------------------------------------------------------- validation


def _is_sx(x: Any) -> bool:
    return isinstance(x, ca.SX | ca.MX)


def _gain(value: Any, name: str) -> Any:
    """A positive scalar (number) or a scalar SX symbol/expression."""
    if _is_sx(value):
        if value.numel() != 1:
            raise ValueError(f"{name}: expected a scalar, got shape {value.shape}")
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive number or a scalar casadi SX, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name}: must be > 0 and finite, got {value!r}")
    return v


def _vector(value: Any, n: int | None, name: str) -> Any:
    """A column of ``n`` finite numbers (DM) or an SX column; ``n=None`` accepts any length."""
    if _is_sx(value):
        v = value if value.shape[1] == 1 else value.T
        if v.shape[1] != 1 or (n is not None and v.shape[0] != n):
            raise ValueError(f"{name}: expected a {n}-vector, got shape {value.shape}")
        return v
    a = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if (n is not None and a.shape != (n,)) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected {n if n else 'a list of'} finite numbers, got {value!r}")
    return ca.DM(a)


def _inertia(value: Any, name: str = "J") -> tuple[Any, Any]:
    """``(J, J^-1)`` for a numeric SPD 3x3 matrix (DM) or a 3x3 SX (inverse by adjugate)."""
    if _is_sx(value):
        if value.shape != (3, 3):
            raise ValueError(f"{name}: expected a 3x3 matrix, got shape {value.shape}")
        return value, inv3(value)
    J = np.asarray(value, dtype=float)
    if J.shape == ():
        J = float(J) * np.eye(3)
    if J.shape != (3, 3) or not np.all(np.isfinite(J)):
        raise ValueError(f"{name}: expected a finite 3x3 matrix (kg m^2), got {value!r}")
    if not np.allclose(J, J.T, rtol=0, atol=1e-12 * max(1.0, np.abs(J).max())):
        raise ValueError(f"{name}: inertia must be symmetric, got {J.tolist()}")
    if np.linalg.eigvalsh(J)[0] <= INERTIA_PD_MIN:
        raise ValueError(f"{name}: inertia must be positive definite, eigenvalues {np.linalg.eigvalsh(J)}")
    return ca.DM(J), ca.DM(np.linalg.inv(J))


def sgn(x: Any) -> Any:
    """The thesis's sign: ``1`` for ``x >= 0``, ``-1`` otherwise (``casadi.sign`` would give 0 at 0)."""
    return ca.if_else(x >= 0, 1, -1)


# ----------------------------------------------------------------------------------- elimination check


def _eliminate(
    expr: ca.SX,
    plant_syms: Sequence[ca.SX],
    samplers: Sequence[Callable[[Any], Any]],
    other: ca.SX,
    context: str,
) -> ca.SX:
    """Set ``plant_syms`` to fixed values after checking that ``expr`` does not depend on them.

    ``expr`` is evaluated at random values of the plant symbols (drawn by ``samplers``) and random values of
    ``other`` (the error state and parameters, standard normal); a spread larger than
    :data:`ERROR_SYSTEM_IDENTITY_REL` means the elimination failed and raises ``ValueError``. The plant
    symbols are then replaced by the first sampler's reference value (``samplers[i](None)``).
    """
    rng = np.random.default_rng(_IDENTITY_SEED)
    plant = ca.vertcat(*plant_syms)
    fun = ca.Function("elim", [plant, other], [expr])
    for _ in range(4):
        o = rng.standard_normal(other.shape[0])
        vals = []
        for _ in range(4):
            p = np.concatenate([np.atleast_1d(s(rng)) for s in samplers])
            vals.append(np.array(fun(p, o)).ravel())
        spread = np.max(np.abs(np.array(vals) - vals[0]))
        scale = max(1.0, np.max(np.abs(vals[0])))
        if spread > ERROR_SYSTEM_IDENTITY_REL * scale:
            raise ValueError(
                f"{context}: the error dynamics still depend on the plant state (spread {spread:.3g})"
            )
    ref = ca.vertcat(*[ca.DM(np.atleast_1d(s(None))) for s in samplers])
    return ca.substitute(expr, plant, ref)


def _unit_quaternion_sampler(rng: Any) -> np.ndarray:
    if rng is None:
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def _normal_sampler(n: int) -> Callable[[Any], np.ndarray]:
    def sample(rng: Any) -> np.ndarray:
        return np.zeros(n) if rng is None else rng.standard_normal(n)

    return sample


def _free(*exprs: Any) -> ca.SX:
    syms: list[ca.SX] = []
    seen: set[int] = set()
    for e in exprs:
        if _is_sx(e):
            for s in ca.symvar(e):
                if s.__hash__() not in seen:
                    seen.add(s.__hash__())
                    syms.append(s)
    return ca.vertcat(*syms) if syms else ca.SX(0, 1)


# -------------------------------------------------------------------------------------- force (linear)


def force_error_system(m: Any, kp: Any, kv: Any, f0: Any) -> ErrorSystem:
    """Error system of the linear force estimator (3.22) under a constant environment force ``f0``.

    Derived by composing the plant ``p' = v, m v' = f_obs + f0`` (3.23) with the observer
    ``x_hat' = v_hat + (kv/m) x_err, v_hat' = f_obs/m + (kp/m) x_err`` and differentiating
    ``(x_err, v_err) = (p - x_hat, v - v_hat)``; the result must not depend on ``p``, ``v`` or ``f_obs``.

    Parameters
    ----------
    m : float or SX
        Mass, kg (> 0).
    kp, kv : float or SX
        Observer gains, N/m and N s/m (> 0).
    f0 : float, sequence or SX
        Constant environment force, N; its length (1 or 3) is the number of axes.

    Returns
    -------
    ErrorSystem
        States ``(x_err_*, v_err_*)`` (m, m/s); equilibrium (3.26)-(3.27) ``x_err = f0/kp``,
        ``v_err = kv f0 / (m kp)``.
    """
    m = _gain(m, "m")
    kp = _gain(kp, "kp")
    kv = _gain(kv, "kv")
    f0v = _vector(f0, None, "f0")
    n = f0v.shape[0]
    axes = ("x", "y", "z")[:n] if n <= 3 else tuple(str(i) for i in range(n))
    p = ca.SX.sym("p", n)
    v = ca.SX.sym("v", n)
    xh = ca.SX.sym("x_hat", n)
    vh = ca.SX.sym("v_hat", n)
    f_obs = ca.SX.sym("f_obs", n)
    z = ca.vertcat(p, v, xh, vh)
    x_err_z = p - xh
    zdot = ca.vertcat(v, (f_obs + f0v) / m, vh + kv / m * x_err_z, f_obs / m + kp / m * x_err_z)
    err_map = ca.vertcat(p - xh, v - vh)
    rate = ca.jtimes(err_map, z, zdot)
    xe = ca.SX.sym("x_err", n)
    ve = ca.SX.sym("v_err", n)
    rate = ca.substitute(rate, ca.vertcat(xh, vh), ca.vertcat(p - xe, v - ve))
    rate = _eliminate(
        rate,
        [p, v, f_obs],
        [_normal_sampler(n), _normal_sampler(n), _normal_sampler(n)],
        ca.vertcat(xe, ve, _free(m, kp, kv, f0v)),
        "force_error_system",
    )
    states = ca.vertcat(xe, ve)
    names = tuple(f"x_err_{a}" for a in axes) + tuple(f"v_err_{a}" for a in axes)
    eq: dict[str, Any] = {}
    for i, a in enumerate(axes):
        eq[f"x_err_{a}"] = f0v[i] / kp
        eq[f"v_err_{a}"] = kv * f0v[i] / (m * kp)
    return ErrorSystem(
        states=states,
        state_names=names,
        f=ca.simplify(rate),
        params={"m": m, "kp": kp, "kv": kv, "f0": f0v},
        equilibrium=eq,
        description=(
            "Linear force estimator (3.22) error system, derived from plant (3.23) and observer; "
            "m x_err'' + kv x_err' + kp x_err = f_env (3.25). States x_err (m), v_err (m/s). "
            "Equilibrium (3.26)-(3.27): x_err = f0/kp, v_err = kv f0/(m kp)."
        ),
        aux={"x_err": xe, "v_err": ve},
    )


def force_estimator_transfer(m: float, kp: float, kv: float) -> control.TransferFunction:
    """``f_est / f_env = kp / (m s^2 + kv s + kp)`` (one axis), linearised from the derived error system.

    The transfer function is built from the derived :func:`force_error_system` (A = df/dx, B = df/df0,
    C = kp [1 0]) with python-control, not from the printed formula.
    """
    import control

    f0 = ca.SX.sym("f0")
    sys = force_error_system(m, kp, kv, f0)
    ss = linearise(sys, f0, output=float(_gain(kp, "kp")) * sys.states[0])
    return control.ss2tf(ss)


def linearise(
    system: ErrorSystem,
    inputs: ca.SX,
    output: ca.SX,
    at: Mapping[str, float] | None = None,
    keep: Sequence[str] | None = None,
) -> control.StateSpace:
    """Linearise ``system`` about a point (default: the origin of the states, inputs zero).

    Parameters
    ----------
    system : ErrorSystem
        Must have numeric parameters apart from ``inputs``.
    inputs : SX
        Column of symbols of ``system.f`` treated as inputs.
    output : SX
        Output expression in the states.
    at : dict, optional
        State name to value at the linearisation point (unlisted states are 0).
    keep : sequence of str, optional
        States to keep (the rest are dropped, e.g. ``e0`` whose linearised rate is identically zero).
    """
    import control

    at = dict(at or {})
    x0 = ca.DM([at.get(n, 0.0) for n in system.state_names])
    u0 = ca.DM.zeros(inputs.shape[0])
    A = ca.jacobian(system.f, system.states)
    B = ca.jacobian(system.f, inputs)
    C = ca.jacobian(output, system.states)
    fun = ca.Function("lin", [system.states, inputs], [A, B, C])
    Av, Bv, Cv = (np.array(M, dtype=float) for M in fun(x0, u0))
    idx = (
        list(range(len(system.state_names))) if keep is None else [system.state_names.index(k) for k in keep]
    )
    return control.ss(Av[np.ix_(idx, idx)], Bv[idx, :], Cv[:, idx], np.zeros((Cv.shape[0], Bv.shape[1])))


# ------------------------------------------------------------------------------------ torque (attitude)


def _composed_torque_rates(
    J: Any, Jinv: Any, kp: Any, kv: Any, tau0: Any, hemisphere: bool
) -> dict[str, Any]:
    """Compose plant and observer (3.28) and return the error rate before elimination."""
    q = ca.SX.sym("q", 4)
    h = ca.SX.sym("h", 3)
    qh = ca.SX.sym("q_hat", 4)
    hh = ca.SX.sym("h_hat", 3)
    tau_app = ca.SX.sym("tau_applied", 3)
    z = ca.vertcat(q, h, qh, hh)
    err_q = quat_multiply(q, quat_conjugate(qh))
    s = 1 if hemisphere else sgn(err_q[0])
    e_s = err_q[1:4] * s
    omega = ca.mtimes(Jinv, h)  # the body's inertial angular velocity
    omega_hat = ca.mtimes(Jinv, hh)
    w_obs = omega_hat + kv * ca.mtimes(Jinv, e_s)
    zdot = ca.vertcat(
        kinematics_inertial(q, omega),
        tau_app + tau0,
        kinematics_inertial(qh, w_obs),
        tau_app + kp / 2 * ca.mtimes(Jinv, e_s),
    )
    err_map = ca.vertcat(h - hh, err_q)
    rate = ca.jtimes(err_map, z, zdot)
    return {"q": q, "h": h, "qh": qh, "hh": hh, "tau_app": tau_app, "rate": rate, "w_obs": w_obs}


def _stationary_point(Jm: Any, kp: Any, kv: Any, tau0v: Any) -> dict[str, Any]:
    """The stationary point (3.30) on the hemisphere e0 > 0: e = (2/kp) J tau0, mu = kv e."""
    e_eq = 2 / kp * ca.mtimes(Jm, tau0v)
    return {
        "mu_x": kv * e_eq[0],
        "mu_y": kv * e_eq[1],
        "mu_z": kv * e_eq[2],
        "e0": ca.sqrt(1 - ca.dot(e_eq, e_eq)),
        "e_x": e_eq[0],
        "e_y": e_eq[1],
        "e_z": e_eq[2],
    }


def torque_error_system_3d(
    J: Any, kp: Any, kv: Any, tau0: Any, omega: Any = None, hemisphere: bool = False
) -> ErrorSystem:
    """Derived 3-D error system of Salcudean's observer (3.28) used as a torque estimator.

    The plant (``h' = tau_applied + tau_env``, ``q' = 1/2 (0, omega) (x) q``, ``omega = J^-1 h``) and the
    observer are composed; ``(mu, e) = (h - h_hat, q (x) conj(q_hat))`` is differentiated along them, and
    ``q_hat = conj(e) (x) q``, ``h_hat = h - mu``, ``h = J omega`` are substituted; the result is checked not
    to
    depend on ``q`` (random unit quaternions) or on the applied torque.

    Parameters
    ----------
    J : 3x3 array or SX
        Inertia about the centre of mass in **inertial** coordinates at the instant, kg m^2 (constant while
        the body is at rest).
    kp : float or SX
        Observer stiffness gain, kg^2 m^4 s^-2 (N m kg m^2: J^-1 multiplies it in (3.28)).
    kv : float or SX
        Observer damping gain, N m s.
    tau0 : 3-vector or SX
        Constant environment torque, inertial coordinates, N m.
    omega : 3-vector or SX, optional
        The body's inertial angular velocity (rad/s); ``None`` or zero is a body at rest.
    hemisphere : bool
        Use ``sgn(e0) = +1`` (polynomial right-hand side, valid on ``e0 >= 0``).

    Returns
    -------
    ErrorSystem
        States ``(mu (N m s), e0, e)``; equilibrium (3.30) on the ``e0 > 0`` branch:
        ``e = (2/kp) J tau0``, ``mu = kv e``, ``e0 = sqrt(1 - e^T e)`` (stationary only at rest).
    """
    kp = _gain(kp, "kp")
    kv = _gain(kv, "kv")
    Jm, Jinv = _inertia(J)
    tau0v = _vector(tau0, 3, "tau0")
    w_body = ca.DM.zeros(3) if omega is None else _vector(omega, 3, "omega")
    c = _composed_torque_rates(Jm, Jinv, kp, kv, tau0v, hemisphere)
    mu = ca.SX.sym("mu", 3)
    eq = ca.SX.sym("e_q", 4)
    w_sym = ca.SX.sym("omega", 3)
    rate = ca.substitute(
        c["rate"],
        ca.vertcat(c["qh"], c["hh"]),
        ca.vertcat(quat_multiply(quat_conjugate(eq), c["q"]), c["h"] - mu),
    )
    rate = ca.substitute(rate, c["h"], ca.mtimes(Jm, w_sym))
    rate = _eliminate(
        rate,
        [c["q"], c["tau_app"]],
        [_unit_quaternion_sampler, _normal_sampler(3)],
        ca.vertcat(mu, eq, w_sym, _free(Jm, kp, kv, tau0v)),
        "torque_error_system_3d",
    )
    rate = ca.substitute(rate, w_sym, w_body)
    rate = ca.simplify(rate)
    e0, e = eq[0], eq[1:4]
    s = 1 if hemisphere else sgn(e0)
    equilibrium = _stationary_point(Jm, kp, kv, tau0v)
    w_rel = ca.mtimes(Jinv, mu - kv * e * s)
    at_rest = omega is None or (not _is_sx(w_body) and float(ca.norm_2(w_body)) == 0.0)
    return ErrorSystem(
        states=ca.vertcat(mu, eq),
        state_names=TORQUE_STATE_NAMES,
        f=rate,
        params={"J": Jm, "kp": kp, "kv": kv, "tau0": tau0v, "omega": w_body},
        equilibrium=equilibrium,
        description=(
            "Torque estimator (Salcudean observer (3.28)) error system, DERIVED by composing plant and "
            "observer; e = q (x) conj(q_hat) with its vector part in inertial coordinates; "
            f"{'sgn(e0) = +1 (hemisphere, polynomial)' if hemisphere else 'sgn(e0) as in the thesis'}; "
            + (
                "body at rest (omega = 0). "
                if at_rest
                else "body angular velocity omega (inertial) as a parameter. "
            )
            + "mu' = tau0 - (kp/2) J^-1 e s; e0' = -1/2 e^T J^-1 (mu - kv e s); "
            "e' = 1/2 [e0 I + [e x]] J^-1 (mu - kv e s) - e x omega. States mu (N m s), e0, e. "
            "Equilibrium (3.30), e0 > 0 branch (the e0 < 0 branch is -e, the same rotation)."
        ),
        aux={"w_rel": w_rel, "e": e, "e0": e0, "omega": w_body, "sgn": s, "J_inv": Jinv},
    )


def torque_error_system_3d_hemisphere(J: Any, kp: Any, kv: Any, tau0: Any, omega: Any = None) -> ErrorSystem:
    """:func:`torque_error_system_3d` with ``sgn(e0) = +1``: a polynomial right-hand side for SOS work."""
    return torque_error_system_3d(J, kp, kv, tau0, omega=omega, hemisphere=True)


def printed_torque_error_system_3d(
    J: Any = None,
    kp: Any = 0.16,
    kv: Any = 0.45,
    tau0: Any = (0, 0, 0),
    equation: str = "3.29",
    hemisphere: bool = False,
) -> ErrorSystem:
    """The torque estimator's error system as printed: (3.29), or (4.60) for the unit sphere ``J = I``.

    (3.29): ``mu' = tau_env - (kp/2) J^-1 e s``, ``e0' = -1/2 e^T J^-1 (mu - kv e s)``,
    ``e' = 1/2 [e0 I - [e x]] J^-1 (mu - kv e s)``, ``s = sgn(e0)``. Transcribed from the equation key, NOT
    derived; compare with :func:`torque_error_system_3d` through :func:`compare_error_systems`.

    Parameters
    ----------
    J : 3x3 array or SX, optional
        Inertia (kg m^2); required for (3.29); for (4.60) it must be omitted or the identity.
    kp, kv : float or SX
        Gains, kg^2 m^4 s^-2 and N m s.
    tau0 : 3-vector or SX
        Environment torque, N m.
    equation : {"3.29", "4.60"}
    hemisphere : bool
        ``sgn(e0) = +1``.
    """
    if equation not in ("3.29", "4.60"):
        raise ValueError(
            f"printed_torque_error_system_3d: equation must be '3.29' or '4.60', got {equation!r}"
        )
    if equation == "4.60":
        if J is not None and not (not _is_sx(J) and np.allclose(np.asarray(J, dtype=float), np.eye(3))):
            raise ValueError("printed (4.60) is the unit uniform sphere: J must be omitted or the identity")
        J = np.eye(3)
    if J is None:
        raise ValueError("printed (3.29) needs the inertia J (3x3, kg m^2)")
    kp = _gain(kp, "kp")
    kv = _gain(kv, "kv")
    Jm, Jinv = _inertia(J)
    tau0v = _vector(tau0, 3, "tau0")
    mu = ca.SX.sym("mu", 3)
    eq = ca.SX.sym("e_q", 4)
    e0, e = eq[0], eq[1:4]
    s = 1 if hemisphere else sgn(e0)
    w_rel = ca.mtimes(Jinv, mu - kv * e * s)
    f = ca.vertcat(
        tau0v - kp / 2 * ca.mtimes(Jinv, e * s),
        -0.5 * ca.dot(e, w_rel),
        0.5 * ca.mtimes(e0 * ca.SX.eye(3) - skew(e), w_rel),
    )
    equilibrium = _stationary_point(Jm, kp, kv, tau0v)
    return ErrorSystem(
        states=ca.vertcat(mu, eq),
        state_names=TORQUE_STATE_NAMES,
        f=f,
        params={"J": Jm, "kp": kp, "kv": kv, "tau0": tau0v},
        equilibrium=equilibrium,
        description=f"Torque estimator error system AS PRINTED ({equation}), transcribed, not derived.",
        aux={"w_rel": w_rel, "e": e, "e0": e0, "sgn": s, "J_inv": Jinv},
    )


def torque_error_system_1d(J: Any, kp: Any, kv: Any, tau0: Any, quaternion_sign: bool = False) -> ErrorSystem:
    """Derived one-degree-of-freedom torque estimator error system (4.42)-(4.43).

    Plant ``theta' = omega, J omega' = tau_obs + tau0``; observer (4.42), read as the one-axis restriction of
    (3.28): ``J omega_hat' = tau_obs + (kp/2) J^-1 sin(phi/2) s``,
    ``theta_hat' = omega_hat + kv J^-1 sin(phi/2)
    s``, with ``phi = theta - theta_hat`` and ``s = 1`` as printed in (4.42), or ``s = sgn(cos(phi/2))`` (the
    3-D observer's sign) when ``quaternion_sign``. The OCR of (4.42) shows the ``J^-1`` in the momentum
    correction; the equation key's (4.44) ``phi = 2 asin(2 tau0/kp)`` omits it (the two agree for ``J = 1``,
    or with ``kp`` read as ``kp J^-1``).

    Returns
    -------
    ErrorSystem
        States ``(phi (rad), w (rad/s))``, ``w = omega - omega_hat``; equilibrium (4.44) with the ``J``:
        ``phi = 2 asin(2 J tau0/kp)``, ``w = kv J^-1 (2 J tau0 / kp)`` (exists for ``|J tau0| < kp/2``).
    """
    J = _gain(J, "J")
    kp = _gain(kp, "kp")
    kv = _gain(kv, "kv")
    tau0 = tau0 if _is_sx(tau0) else float(tau0)
    th, w, thh, wh, tau = (ca.SX.sym(n) for n in ("theta", "omega", "theta_hat", "omega_hat", "tau_obs"))
    z = ca.vertcat(th, w, thh, wh)
    phi_z = th - thh
    corr = ca.sin(phi_z / 2) * (sgn(ca.cos(phi_z / 2)) if quaternion_sign else 1)
    zdot = ca.vertcat(w, (tau + tau0) / J, wh + kv / J * corr, (tau + kp / 2 * corr / J) / J)
    rate = ca.jtimes(ca.vertcat(th - thh, w - wh), z, zdot)
    phi, we = ca.SX.sym("phi"), ca.SX.sym("w")
    rate = ca.substitute(rate, ca.vertcat(thh, wh), ca.vertcat(th - phi, w - we))
    rate = _eliminate(
        rate,
        [th, w, tau],
        [_normal_sampler(1)] * 3,
        ca.vertcat(phi, we, _free(J, kp, kv, tau0)),
        "torque_error_system_1d",
    )
    phi_eq = 2 * ca.asin(2 * J * tau0 / kp)
    return ErrorSystem(
        states=ca.vertcat(phi, we),
        state_names=("phi", "w"),
        f=ca.simplify(rate),
        params={"J": J, "kp": kp, "kv": kv, "tau0": tau0},
        equilibrium={"phi": phi_eq, "w": kv / J * 2 * J * tau0 / kp},
        description=(
            "One-axis torque estimator (4.42) error system, derived: J w' = tau0 - (kp/2) J^-1 sin(phi/2) s, "
            "phi' = w - kv J^-1 sin(phi/2) s; "
            + ("s = sgn(cos(phi/2)) (3-D observer on one axis). " if quaternion_sign else "s = 1 as (4.42). ")
            + "Equilibrium (4.44); for polynomial work see "
            "workbench.lyapunov.polynomial.half_angle_substitution."
        ),
    )


# ---------------------------------------------------------------------------------------- comparison


def _sample_values(syms: ca.SX, names: Sequence[str], states: ca.SX, rng: np.random.Generator) -> np.ndarray:
    """Random point: unit error quaternion for ``e0..e_z``, normal elsewhere, parameters in [0.5, 1.5]."""
    vals = rng.uniform(0.5, 1.5, syms.shape[0])
    st_ids = {s.__hash__(): i for i, s in enumerate(ca.symvar(states))}
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    quat_names = ("e0", "e_x", "e_y", "e_z")
    for k in range(syms.shape[0]):
        h = syms[k].__hash__()
        if h in st_ids:
            name = names[st_ids[h]]
            vals[k] = q[quat_names.index(name)] if name in quat_names else rng.standard_normal()
    return vals


def _is_zero(expr: ca.SX, states: ca.SX, names: Sequence[str], rng: np.random.Generator) -> bool:
    syms = _free(expr)
    if syms.shape[0] == 0:
        v = float(ca.evalf(expr))
        return abs(v) <= ERROR_SYSTEM_IDENTITY_REL
    fun = ca.Function("z", [syms], [expr])
    for _ in range(_IDENTITY_POINTS):
        v = float(fun(_sample_values(syms, names, states, rng)))
        if abs(v) > ERROR_SYSTEM_IDENTITY_REL:
            return False
    return True


def compare_error_systems(derived: ErrorSystem, printed: ErrorSystem) -> list[Difference]:
    """Every term in which ``derived`` and ``printed`` differ, in words and as an expression.

    States are matched by name and the printed system's symbolic parameters are identified with the
    derived ones of the same name. Each row's difference ``derived - printed`` is tested for zero at random
    points (unit error quaternion). A nonzero difference is split into the part that depends on the body's
    angular velocity ``omega`` (a frame-rotation term) and the rest; recognised patterns are named
    (``frame_rotation``: ``-e x omega``; ``cross_sign``: ``[e x] J^-1 (mu - kv e s)``, the opposite sign of
    the ``[e x]`` term), and whatever is left is reported as ``unexplained``.
    """
    if derived.state_names != printed.state_names:
        raise ValueError(
            f"compare_error_systems: state names differ: {derived.state_names} vs {printed.state_names}"
        )
    f_p = ca.substitute(printed.f, printed.states, derived.states)
    aux_p = {k: ca.substitute(ca.SX(v), printed.states, derived.states) for k, v in printed.aux.items()}
    for name, pv in printed.params.items():
        dv: Any = derived.params.get(name)
        if _is_sx(pv) and _is_sx(dv) and pv.shape == dv.shape and pv.is_symbolic():
            f_p = ca.substitute(f_p, pv, dv)
            aux_p = {k: ca.substitute(v, pv, dv) for k, v in aux_p.items()}
        elif not _is_sx(pv) and not _is_sx(dv) and dv is not None:
            if not np.allclose(np.array(pv, dtype=float), np.array(dv, dtype=float)):
                raise ValueError(f"compare_error_systems: parameter {name} differs numerically")
    rng = np.random.default_rng(_IDENTITY_SEED)
    omega = derived.aux.get("omega")
    patterns: list[tuple[str, str, ca.SX]] = []
    if "e" in derived.aux and "w_rel" in derived.aux:
        e = ca.SX(derived.aux["e"])
        patterns.append(
            (
                "cross_sign",
                "the [e x] term has the opposite sign: derived 1/2 [e0 I + [e x]] J^-1 (mu - kv e sgn e0), "
                "printed "
                "1/2 [e0 I - [e x]] J^-1 (mu - kv e sgn e0); the error quaternion q (x) conj(q_hat) moves at "
                "both ends, and the page treats the whole relative angular velocity as acting on the left",
                ca.mtimes(skew(e), ca.SX(derived.aux["w_rel"])),
            )
        )
        if omega is not None:
            patterns.append(
                (
                    "frame_rotation",
                    "frame-rotation term -e x omega (= omega x e): the vector part of e is in inertial "
                    "coordinates "
                    "and the body's own inertial angular velocity omega rotates it; absent from the page; "
                    "vanishes for a body at rest or omega parallel to e",
                    -ca.cross(e, ca.SX(omega)),
                )
            )
    diffs: list[Difference] = []
    for i, name in enumerate(derived.state_names):
        d = ca.simplify(derived.f[i] - f_p[i])
        if _is_zero(d, derived.states, derived.state_names, rng):
            continue
        remainder = d
        if omega is not None and _is_sx(omega) and not ca.SX(omega).is_constant():
            parts = [ca.substitute(d, ca.SX(omega), ca.SX.zeros(3))]
            parts.append(d - parts[0])
        else:
            parts = [d]
        for part in parts:
            if _is_zero(part, derived.states, derived.state_names, rng):
                continue
            for label, words, pat in patterns:
                if _is_zero(part - pat[i - 4], derived.states, derived.state_names, rng) if i >= 4 else False:
                    diffs.append(Difference(name, label, words, ca.simplify(part)))
                    remainder = remainder - part
                    break
        if not _is_zero(remainder, derived.states, derived.state_names, rng):
            diffs.append(
                Difference(
                    name, "unexplained", "a term not matched by any known pattern", ca.simplify(remainder)
                )
            )
    for dfc in diffs:
        log.debug("derived vs printed: %s", dfc)
    return diffs


def stationary_residual(system: ErrorSystem) -> ca.SX:
    """``f`` at the system's equilibrium: zero where the equilibrium is stationary (e.g. (3.30) at rest)."""
    return ca.simplify(ca.substitute(system.f, system.states, system.equilibrium_vector()))


def small_angle_poles(J: Any, kp: float, kv: float) -> np.ndarray:
    """Poles of the torque estimator linearised about zero error, body at rest, no environment torque.

    The derived 3-D system is linearised in ``(mu, e)`` (``e0`` has identically zero linearised rate and is
    dropped). Compare with the position poles, roots of ``m s^2 + kv s + kp``; the thesis claims (Section
    3.5) that ``J = 0.9 g m^2 I`` with ``kp = 0.16 kg^2 m^4 s^-2``, ``kv = 0.45 N m s`` gives the same
    poles as ``m = 0.5 kg``, ``kp = 25000 N/m``, ``kv = 200 N s/m``. Returns the 6 poles (1/s).
    """
    tau0 = ca.SX.sym("tau0", 3)
    sys = torque_error_system_3d(J, kp, kv, tau0)
    keep = ("mu_x", "mu_y", "mu_z", "e_x", "e_y", "e_z")
    ss = linearise(sys, tau0, output=sys.states[4:7], at={"e0": 1.0}, keep=keep)
    return np.sort_complex(np.linalg.eigvals(ss.A))
