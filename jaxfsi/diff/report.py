"""Figures of an identification (host side, matplotlib with the Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _label(result) -> str:
    return ", ".join(f"{n} = {result.values[n]:.5g}" for n in result.names)


def plot_fit(result, path: str | Path) -> Path:
    """Observed series, first-guess and fitted predictions; residual below."""
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    t = result.t * 1e3
    a0.plot(t, result.observed, ".", ms=2, color="0.6", label="observed")
    a0.plot(t, result.predicted_initial, "--", lw=1, label="first guess")
    a0.plot(t, result.predicted, "-", lw=1.5, label=f"fit: {_label(result)}")
    a0.set_ylabel(result.series)
    a0.legend(fontsize=8)
    a1.plot(t, result.observed - result.predicted, ".", ms=2)
    a1.axhline(0.0, color="k", lw=0.5)
    a1.set_ylabel("observed - fit")
    a1.set_xlabel("t (ms)")
    fig.suptitle(f"{result.scene}: {result.method}, {result.iterations} iterations")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_misfit(result, path: str | Path) -> Path:
    """Loss against iteration (log scale)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    it = [h.iteration for h in result.history]
    ax.semilogy(it, [h.loss for h in result.history], "o-")
    ax.axhline(0.5, color="k", lw=0.5, ls=":", label="noise level (least squares)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("misfit")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
