"""The RCC study's figures (matplotlib, Agg): Figs 6.26, 6.27 and 6.28/6.29 analogues and the stability
chart (largest stable stiffness against distance; the saturated-coil shaking test).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from workbench.studies.rcc.settings import LOST_ERROR_M, MODEL_ERROR_TITLE, SATURATION_K, THESIS

__all__ = [
    "fig626",
    "fig627",
    "fig628",
    "stability_chart",
]


def fig626(path: Path, data: Any) -> None:
    """Fig 6.26 analogue: y motion of the reflection point, the flotor origin and the remote centre, from
    :func:`~workbench.studies.rcc.demo_fig626`'s ``(result, points)``; written to ``path`` (PNG)."""
    res, pts = data
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for n, lab in (
        ("image", "reflection point"),
        ("origin", "flotor origin"),
        ("remote_centre", "remote centre"),
    ):
        ax.plot(res.t, pts[n][:, 1] * 1e3, label=lab, lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("y position (mm)")
    ax.set_title("Remote centre at [5,0,0] cm (cf. thesis Fig 6.26)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig627(path: Path, data: Any) -> None:
    """Fig 6.27 analogue: the three points' paths in 3-D (mm), from
    :func:`~workbench.studies.rcc.demo_fig627`'s ``(result, points)``; written to ``path`` (PNG)."""
    _, pts = data
    fig = plt.figure(figsize=(5.5, 5))
    ax = fig.add_subplot(projection="3d")
    for n in ("remote_centre", "origin", "image"):
        v = pts[n] * 1e3
        ax.plot(v[:, 0], v[:, 1], v[:, 2], lw=0.6, label=n.replace("_", " "))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title("Rotator about [0,0,1] cm (cf. Fig 6.27)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig628(path: Path, res: Any) -> None:
    """Figs 6.28/6.29 analogue: quaternion component and estimated torque about x (stiff) and y (compliant)
    of :func:`~workbench.studies.rcc.demo_fig628`'s run; written to ``path`` (PNG)."""
    t = res.t
    b = res.signals["attitude_measured"][:, 1:4]
    tau = res.signals["ctrl.wrench_est"][:, 3:6]
    fig, axs = plt.subplots(2, 2, figsize=(9, 5), sharex=True)
    for j, (i, lab) in enumerate(((0, "x (stiff)"), (1, "y (compliant)"))):
        axs[0, j].plot(t, b[:, i], lw=0.8)
        axs[0, j].set_ylabel(f"q_{'xy'[i]}")
        axs[0, j].set_title(f"rotator about [0,0,5] cm: {lab}")
        axs[1, j].plot(t, tau[:, i] * 1e3, lw=0.6)
        axs[1, j].set_ylabel(f"estimated torque {'xy'[i]} (mN m)")
        axs[1, j].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def stability_chart(
    path: Path, charts: dict[str, dict[str, dict[str, list[float]]]], sat: dict[str, Any]
) -> None:
    """The stability chart: largest stable stiffness (N/m) against remote-centre distance (cm) per velocity
    source and model (left) and the saturated-coil shaking test's peak error (mm, right); ``path`` (PNG)."""
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.4))
    ax = axs[0]
    styles = {"exact model": "-o", MODEL_ERROR_TITLE: "--x"}
    for title, per_src in charts.items():
        for i, (src, d) in enumerate(per_src.items()):
            lab = src if title == "exact model" else None
            ax.semilogy(
                d["distance_cm"], d["stable_N_m"], styles[title], color=f"C{i}", label=lab, ms=4, lw=1
            )
    ax.axhline(THESIS["max_stiffness_N_m"], color="k", lw=0.7, ls=":", label="thesis 8000 N/m")
    ax.axvline(THESIS["stable_distance_cm"], color="grey", lw=0.7, ls=":", label="thesis 10 cm")
    ax.set_xlabel("remote-centre distance along x (cm)")
    ax.set_ylabel("largest stable position stiffness (N/m)")
    ax.set_title(
        "Linearised sampled loop (500 Hz, one-sample delay): solid exact model, dashed m x1.1, J x1.2",
        fontsize=8,
    )
    ax.legend(fontsize=7)
    ax = axs[1]
    for i, (src, rows) in enumerate(sat["runs"].items()):
        ax.semilogy(
            sat["distance_cm"],
            [max(r["peak_error_m"], 1e-6) * 1e3 if np.isfinite(r["peak_error_m"]) else 1e3 for r in rows],
            "-o",
            color=f"C{i}",
            ms=4,
            label=src,
        )
    ax.axhline(LOST_ERROR_M * 1e3, color="r", lw=0.7, ls="--", label="lost (5 mm)")
    ax.axvline(THESIS["stable_distance_cm"], color="grey", lw=0.7, ls=":")
    ax.set_xlabel("remote-centre distance along x (cm)")
    ax.set_ylabel("peak remote-centre error (mm)")
    ax.set_title(f"Saturated coils, hand shaking, K = {SATURATION_K:.0f} N/m (simulation)", fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
