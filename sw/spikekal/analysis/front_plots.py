"""Figures of an exploration's fronts: per scenario, accuracy against time per step and
against LUTs, every measured point drawn, the front of each pair of objectives joined
and labelled by its knobs, the points on the whole front (every objective) filled."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from spikekal.analysis.pareto import ACCURACY, AREA, pareto_mask
from spikekal.errors import UserError

LABELS = {"ratio_kf": "MSE / KF's MSE (mean over states)", "cycles": "cycles per step",
          "us_per_step": "µs per step", "luts": "LUTs", "nj": "nJ per step"}


def pyplot():
    """matplotlib.pyplot, or a UserError saying how to get it or do without."""
    from spikekal.analysis.plots import pyplot as plots_pyplot

    try:
        return plots_pyplot()
    except UserError:
        raise UserError("the fronts' figures need matplotlib: pip install 'spikekal[explore]', "
                        "or --no-plot") from None


def write_front_plots(out: Path, frame, objectives: dict[str, tuple[str, ...]]) -> list[Path]:
    """``front-<scenario>.png`` in ``out`` for each scenario with successful rows."""
    from spikekal.files import write_file

    plt = pyplot()
    paths = []
    for scenario, names in objectives.items():
        rows = frame[(frame["scenario"] == scenario) & (frame["status"] == "ok")]
        pairs = [(names[1], ACCURACY)] + ([(AREA, ACCURACY)] if AREA in names else [])
        fig, axes = plt.subplots(1, len(pairs), figsize=(6.5 * len(pairs), 5), squeeze=False)
        for ax, (x, y) in zip(axes[0], pairs, strict=True):
            _panel(ax, rows, x, y)
        fig.suptitle(f"{scenario}: {len(rows)} design points; filled: on the front of "
                     f"{', '.join(names)}")
        fig.tight_layout()
        buffer = _png(fig)
        plt.close(fig)
        path = out / f"front-{scenario}.png"
        write_file(path, buffer, "--out")
        paths.append(path)
    return paths


def _panel(ax, rows, x: str, y: str) -> None:
    xs, ys = rows[x].to_numpy(dtype=float), rows[y].to_numpy(dtype=float)
    whole = rows["pareto"].to_numpy(dtype=bool)
    ax.scatter(xs[~whole], ys[~whole], s=18, facecolors="none", edgecolors="0.55",
               label="measured")
    ax.scatter(xs[whole], ys[whole], s=22, color="C0", label="on the whole front")
    pair = pareto_mask(np.column_stack([xs, ys]))
    order = np.argsort(xs[pair], kind="stable")
    ax.step(xs[pair][order], ys[pair][order], where="post", color="C1", lw=1,
            label="front of these two")
    for i in np.flatnonzero(pair):
        ax.annotate(rows["point"].iloc[i], (xs[i], ys[i]), fontsize=6, xytext=(3, 3),
                    textcoords="offset points")
    ax.set_xlabel(LABELS.get(x, x))
    ax.set_ylabel(LABELS.get(y, y))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _png(fig) -> bytes:
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    return buffer.getvalue()
