"""Figures of experiment runs, drawn like the papers' (matplotlib, no screen)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sim.experiments import Experiment, ExperimentResult  # noqa: E402


def plot_experiment(exp: Experiment, result: ExperimentResult, path: Path) -> None:
    rows = exp.figure or (("error", "error"),)
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.2 * len(rows)), sharex=True, squeeze=False)
    for ax, (column, label) in zip(axes[:, 0], rows):
        for variant, trace in result.traces.items():
            if column in trace:
                ax.plot(trace["t"], trace[column], lw=0.8, label=variant)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{exp.title} ({exp.name})")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
