"""The guarantee's figure: certified angular-velocity-estimate error against torque, both bodies."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from workbench.studies.guarantee.measure import GuaranteeRow

__all__ = ["radius_figure"]


def radius_figure(rows: Sequence[GuaranteeRow], path: Path, coil_torque_N_m: float | None = None) -> Path:
    """Certified ``|w_err|`` (rad/s) against the torque (N m, along the largest principal axis) per body.

    Only validated rows are drawn as certified (filled markers); the sampled upper bound of the same radius
    is drawn dashed (numerical evidence), and the coils' largest torque in every direction as a vertical line.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for body, marker in zip(dict.fromkeys(r.body for r in rows), ("o", "s", "^", "v"), strict=False):
        sel = [r for r in rows if r.body == body]
        label = sel[0].label
        # a radius of 0 (the fresh start outside the region) has no place on a log axis: not drawn
        drawn = [
            r for r in sel if r.region.validated and r.radii.w_err_checked and r.radii.w_err_rad_per_s > 0
        ]
        tau = [r.radii.torque_weakest_N_m for r in drawn]
        w = [r.radii.w_err_rad_per_s for r in drawn]
        line = ax.plot(tau, w, marker=marker, label=f"{label}: certified (exact check)")[0]
        ub = [(r.radii.torque_weakest_N_m, r.radii.w_err_upper_rad_per_s) for r in drawn]
        if ub:
            ax.plot(
                *zip(*ub, strict=True),
                ls="--",
                color=line.get_color(),
                alpha=0.6,
                label=f"{label}: sampled upper bound",
            )
    if coil_torque_N_m is not None:
        ax.axvline(coil_torque_N_m, color="k", lw=0.8, ls=":", label="coils' torque in every direction")
    ax.set_xlabel("environment torque |tau0| along the largest principal axis (N m)")
    ax.set_ylabel("certified |w_err| (rad/s), attitude estimate correct")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
