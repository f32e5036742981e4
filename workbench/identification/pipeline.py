"""The one call from a log to an estimate: the motion terms (:func:`motion_from_log`) with the method's
prefilter, then batch, recursive or physically consistent least squares."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

from workbench.identification.batch_least_squares import consistent_least_squares, least_squares
from workbench.identification.errors import IdentificationError
from workbench.identification.log_format import IdentificationLog
from workbench.identification.motion import FilterKind, motion_from_log
from workbench.identification.prefilter import DEFAULT_CUTOFF_HZ
from workbench.identification.recursive import FORGETTING_FACTOR, recursive_least_squares
from workbench.identification.result import IdentificationResult

__all__ = ["Method", "identify"]

Method = Literal["ls", "rls", "consistent"]


def identify(
    log: IdentificationLog,
    method: Method = "ls",
    *,
    prefilter: FilterKind | None = None,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    align: bool = True,
    forgetting: float = FORGETTING_FACTOR,
    check_excitation: bool = True,
    sample_age_s: Sequence[float] | None = None,
) -> IdentificationResult:
    """Identify the inertial parameters from a log.

    Parameters
    ----------
    log : IdentificationLog
        A validated log.
    method : {"ls", "rls", "consistent"}
        Offline least squares, recursive least squares, or physically consistent least squares.
    prefilter : {"elliptic", "butterworth", "none"}, optional
        Default: the thesis's choice for the method, the zero-phase elliptic filter offline and the causal
        Butterworth with delay compensation for RLS.
    cutoff_hz : float
        Prefilter cutoff, Hz.
    align : bool
        Align the wrench with the central differences (see :func:`motion_from_log`).
    forgetting : float
        RLS forgetting factor.
    check_excitation : bool
        Raise :class:`PoorExcitationError` on poor excitation.
    sample_age_s : sequence of 6 floats, optional
        Acquisition timing of the pose coordinates (see :func:`motion_from_log`), s.
    """
    if method not in ("ls", "rls", "consistent"):
        raise IdentificationError(f"method must be 'ls', 'rls' or 'consistent', got {method!r}")
    if prefilter is None:
        prefilter = "butterworth" if method == "rls" else "elliptic"
    motion = motion_from_log(
        log, prefilter=prefilter, cutoff_hz=cutoff_hz, align=align, sample_age_s=sample_age_s
    )
    kw: dict[str, Any] = {
        "rate_hz": log.rate_hz,
        "cutoff_hz": cutoff_hz,
        "source": log.source,
        "check_excitation": check_excitation,
    }
    if method == "ls":
        return least_squares(motion, **kw)
    if method == "consistent":
        return consistent_least_squares(motion, **kw)
    return recursive_least_squares(motion, forgetting=forgetting, **kw)[0]
