"""The identification study's figures (matplotlib, Agg): RLS convergence like Fig 2.7, and the filtered
and unfiltered accelerations and their spectrum like Figs 2.8 and 2.9, as report blocks.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal as sig

from workbench.core.units import CM, G_M2
from workbench.identification import DEFAULT_CUTOFF_HZ, FORGETTING_FACTOR, motion_from_log
from workbench.studies.identification.configuration import ConfigurationStudy, rls_vs_ls
from workbench.studies.identification.settings import EXCITATION_BAND_HZ

__all__ = [
    "figure_blocks",
]


def figure_blocks(out: Path, studies: Sequence[ConfigurationStudy], rate: float) -> list[Any]:
    """Fig 2.7 (RLS convergence), Figs 2.8 and 2.9 (filtered and unfiltered acceleration, spectrum)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.report.section import Block

    blocks = []
    for s in studies:
        if s.rls_history is None or s.rls_times is None:
            continue
        step = max(1, s.rls_history.shape[0] // 1500)  # a line of 1500 points shows the convergence
        h, t = s.rls_history[::step], s.rls_times[::step]
        fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        names = ("J11", "J12", "J13", "J22", "J23", "J33")
        for k, n in enumerate(names):
            (line,) = ax[0].plot(t, h[:, 4 + k] / G_M2, label=n)
            ax[0].axhline(s.ls.theta[4 + k] / G_M2, ls=":", color=line.get_color())
        ax[0].set_ylabel("inertia about o_F (g m^2)")
        ax[0].legend(ncol=6, fontsize=8, loc="upper right")
        J_all = np.concatenate([s.ls.theta[4:], s.truth.theta[4:]]) / G_M2
        pad = 0.3 * (J_all.max() - J_all.min()) + 0.1
        ax[0].set_ylim(J_all.min() - pad, J_all.max() + pad)
        ax[1].plot(t, h[:, 0], color="k")
        ax[1].axhline(s.ls.mass, ls=":", color="k")
        ax[1].set_ylim(s.truth.mass * 0.97, s.truth.mass * 1.03)
        ax[1].set_ylabel("mass (kg)")
        com = h[:, 1:4] / np.maximum(h[:, :1], 1e-9)
        for k, n in enumerate("xyz"):
            (line,) = ax[2].plot(t, com[:, k] / CM, label=f"c_{n}")
            ax[2].axhline(s.ls.com[k] / CM, ls=":", color=line.get_color())
        c_all = np.concatenate([s.ls.com, s.truth.com]) / CM
        ax[2].set_ylim(c_all.min() - 0.5, c_all.max() + 0.5)
        ax[2].set_ylabel("centre of mass (cm)")
        ax[2].legend(ncol=3, fontsize=8, loc="upper right")
        ax[2].set_xlabel("time (s)")
        fig.suptitle(f"RLS estimates (forgetting factor {FORGETTING_FACTOR}), {s.name}; dotted: LS")
        fig.tight_layout()
        path = f"rls_convergence_{s.name}.png"
        fig.savefig(out / path, dpi=72)
        plt.close(fig)
        blocks.append(
            Block(
                "figure",
                f"Like Fig 2.7: RLS parameter estimates against time for {s.name} (causal Butterworth "
                "prefilter); dotted lines are the LS values. Ends within "
                f"{100 * rls_vs_ls(s.rls, s.ls)['max']:.2f} % of LS.",
                path=path,
            )
        )

    s0 = studies[0]
    if s0.log is not None:
        raw = motion_from_log(s0.log, prefilter="none", sample_age_s=None)
        filt = motion_from_log(s0.log, prefilter="elliptic", sample_age_s=None)
        t = raw.index / rate
        win = (t >= 5.0) & (t < 5.2)
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(t[win], raw.a_minus_g[win, 0], lw=0.8, label="unfiltered positions")
        ax.plot(t[win], filt.a_minus_g[win, 0], lw=1.6, label=f"elliptic prefilter, {DEFAULT_CUTOFF_HZ} Hz")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("acceleration x, body frame (m/s^2)")
        ax.legend(loc="upper right")
        fig.tight_layout()
        fig.savefig(out / "acceleration.png", dpi=72)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(9, 4))
        for m, label in ((raw, "unfiltered positions"), (filt, "elliptic prefilter")):
            f, P = sig.welch(m.a_minus_g[:, 0], fs=rate, nperseg=1024)
            ax.semilogy(f, P, label=label)
        ax.axvline(DEFAULT_CUTOFF_HZ, color="k", ls=":", label=f"cutoff {DEFAULT_CUTOFF_HZ} Hz")
        ax.axvspan(*EXCITATION_BAND_HZ, color="0.9", label="excitation band")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("PSD of acceleration x ((m/s^2)^2/Hz)")
        ax.legend(loc="lower left")
        fig.tight_layout()
        fig.savefig(out / "acceleration_spectrum.png", dpi=72)
        plt.close(fig)
        blocks += [
            Block(
                "figure",
                f"Like Fig 2.8: acceleration of the origin (body x) of {s0.name} from the identification "
                "log, by central differences of the unfiltered and of the prefiltered positions (0.2 s).",
                path="acceleration.png",
            ),
            Block(
                "figure",
                "Like Fig 2.9: power spectrum of the same accelerations (Welch). The white position noise "
                "appears with slope f^4; the signal fills the excitation band below the prefilter cutoff.",
                path="acceleration_spectrum.png",
            ),
        ]
    return blocks
