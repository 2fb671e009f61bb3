"""Figures in the shape of the paper's Figs 3-5: truth, observations and estimates per
state over time, and each gain element over time; beside them each method's error over
time, the ablation rows included (on a 200 px axis a 0.1 px error is invisible in a
trajectory). matplotlib is imported here only."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from spikekal.errors import UserError

# Methods drawn in the figures (all rows would crowd them); the rest are in the tables.
SHOWN = ("KF", "EKF", "Oracle KF", "Oracle EKF", "Adaptive KF", "SNN Kalman", "Spike-Kal")
# Methods in the error-over-time figure: the classical rivals, Spike-Kal and its ablations.
ERROR_SHOWN = ("KF", "EKF", "Oracle KF", "Oracle EKF", "Adaptive KF", "IMM", "Spike-Kal",
               "Spike-Kal (teacher only)", "Spike-Kal (decoder only)", "Spike-Kal (one-multiply)")
ERROR_WINDOW_S = 1.0      # the moving average of the squared error, in seconds


def pyplot():
    """matplotlib.pyplot on the Agg backend, or a UserError saying how to install it."""
    try:
        import matplotlib
    except ModuleNotFoundError:
        raise UserError("--plot needs matplotlib: pip install 'spikekal[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def write_figures(out: Path, name: str, traces: dict) -> list[Path]:
    """Write ``<name>-trajectories.png``, ``<name>-error.png`` (with truth),
    ``<name>-gain.png`` and ``<name>-network-share.png`` for one seed's run."""
    plt = pyplot()
    scenario = traces["scenario"]
    time = np.arange(scenario.T) * scenario.dt
    shown = [m for m in traces["estimates"] if m in SHOWN]

    rows = len(scenario.reported)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.3 * rows), sharex=True, squeeze=False)
    observed = {int(np.flatnonzero(scenario.H[j])[0]): j for j in range(scenario.m)}
    for ax, i in zip(axes[:, 0], scenario.reported, strict=True):
        if i in observed:
            ax.plot(time, scenario.obs[:, observed[i]], ".", ms=1.5, color="0.7",
                    label="observation")
        if scenario.truth is not None:
            ax.plot(time, scenario.truth[:, i], color="k", lw=1.2, label="truth")
        for method in shown:
            ax.plot(time, traces["estimates"][method][:, i], lw=0.8, label=method)
        if scenario.truth is not None:    # a diverging estimate must not flatten the others
            low, high = np.nanmin(scenario.truth[:, i]), np.nanmax(scenario.truth[:, i])
            pad = 0.25 * (high - low) + 1e-9
            ax.set_ylim(low - pad, high + pad)
        ax.set_ylabel(scenario.state_names[i])
    paths = [out / f"{name}-trajectories.png"]
    _finish(plt, fig, axes, f"{name}: truth, observations and estimates (seed {scenario.seed})",
            paths[0], columns=4)
    if scenario.truth is not None:
        paths.append(_error_over_time(plt, out, name, traces, time))

    n, m = scenario.n, scenario.m
    fig, axes = plt.subplots(n, m, figsize=(4.5 * m, 1.8 * n), sharex=True, squeeze=False)
    for i in range(n):
        for j in range(m):
            ax = axes[i, j]
            for method in shown:
                ax.plot(time, traces["gains"][method][:, i, j], lw=0.8, label=method)
            ax.set_ylabel(f"K[{scenario.state_names[i]},{j}]", fontsize=8)
    paths.append(out / f"{name}-gain.png")
    _finish(plt, fig, axes, f"{name}: gain over time (seed {scenario.seed})", paths[-1],
            columns=2)
    if "Spike-Kal" in traces.get("shares", {}):
        paths.append(_network_share(plt, out, name, traces, time))
    return paths


def _error_over_time(plt, out: Path, name: str, traces: dict, time: np.ndarray) -> Path:
    """Per reported state, each method's squared error, a moving average over
    ERROR_WINDOW_S, on a log scale (the rivals and Spike-Kal solid, its ablations dashed)."""
    scenario = traces["scenario"]
    shown = [m for m in traces["estimates"] if m in ERROR_SHOWN]
    # at most the run's length: a longer kernel would make the average longer than the run
    window = max(1, min(int(round(ERROR_WINDOW_S / scenario.dt)), len(scenario.truth)))
    kernel = np.ones(window) / window
    rows = len(scenario.reported)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.3 * rows), sharex=True, squeeze=False)
    for ax, i in zip(axes[:, 0], scenario.reported, strict=True):
        for method in shown:
            error = traces["estimates"][method][:, i] - scenario.truth[:, i]
            smooth = np.convolve(error ** 2, kernel, mode="same")
            style = "--" if method.startswith("Spike-Kal (") else "-"
            ax.plot(time, smooth, style, lw=1.2 if method == "Spike-Kal" else 0.8,
                    label=method)
        ax.set_yscale("log")
        ax.set_ylabel(f"{scenario.state_names[i]} error^2", fontsize=8)
    path = out / f"{name}-error.png"
    _finish(plt, fig, axes, f"{name}: squared error, {ERROR_WINDOW_S:g} s moving average "
            f"(seed {scenario.seed}; dashed: Spike-Kal's ablations)", path, columns=3,
            fontsize=6)
    return path


def _network_share(plt, out: Path, name: str, traces: dict, time: np.ndarray) -> Path:
    """Each gain element Spike-Kal uses: K, the network's part, the decoder constant's
    part, the teacher's (the mismatched KF/EKF) and the oracle's gain."""
    scenario = traces["scenario"]
    n, m = scenario.n, scenario.m
    gain = traces["gains"]["Spike-Kal"]
    network = traces["shares"]["Spike-Kal"]
    used = [(i, j) for i in range(n) for j in range(m) if np.any(gain[:, i, j] != 0)]
    from spikekal.models.methods import kalman_name

    kalman = kalman_name("KF", traces["scenario"])
    oracle = "Oracle " + kalman
    fig, axes = plt.subplots(len(used), 1, figsize=(9, 1.9 * len(used)), sharex=True, squeeze=False)
    for ax, (i, j) in zip(axes[:, 0], used, strict=True):
        ax.plot(time, traces["gains"][oracle][:, i, j], color="k", lw=0.8, label=oracle)
        ax.plot(time, traces["gains"][kalman][:, i, j], color="0.6", lw=0.8,
                label=f"teacher ({kalman})")
        ax.plot(time, gain[:, i, j], lw=1.0, label="Spike-Kal K")
        ax.plot(time, network[:, i, j], lw=0.8, label="from the network")
        ax.plot(time, gain[:, i, j] - network[:, i, j], lw=0.8, label="from the constant")
        ax.set_ylabel(f"K[{scenario.state_names[i]},{j}]", fontsize=8)
    path = out / f"{name}-network-share.png"
    _finish(plt, fig, axes, f"{name}: Spike-Kal's gain, the network's and the constant's part "
            f"(seed {scenario.seed})", path, columns=3)
    return path


def machine_figure(file, scenario, x_machine: np.ndarray, golden) -> None:
    """``spikekal run --plot``'s figure, as PNG into the open binary ``file``: truth,
    observations and the machine's estimates (the golden model's are the same, word for
    word) of each reported state."""
    plt = pyplot()
    steps = len(x_machine)
    time = np.arange(steps) * scenario.dt
    rows = len(scenario.reported)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.3 * rows), sharex=True, squeeze=False)
    observed = {int(np.flatnonzero(scenario.H[j])[0]): j for j in range(scenario.m)}
    for ax, i in zip(axes[:, 0], scenario.reported, strict=True):
        if i in observed:
            ax.plot(time, scenario.obs[:steps, observed[i]], ".", ms=1.5, color="0.7",
                    label="observation")
        if scenario.truth is not None:
            ax.plot(time, scenario.truth[:steps, i], color="k", lw=1.2, label="truth")
        ax.plot(time, x_machine[:, i], lw=0.9, label="Spike-Kal on the machine")
        ax.set_ylabel(scenario.state_names[i])
    _finish(plt, fig, axes, f"{scenario.name}: Spike-Kal run as firmware ({steps} steps)",
            file, columns=3)


def _finish(plt, fig, axes, title: str, target, *, columns: int, fontsize: int = 7) -> None:
    """The common end of a figure over time: the legend in the first panel, the time axis
    under the last row, the title; then saved to ``target``, a path (``_save``) or an open
    binary file."""
    axes[0, 0].legend(loc="upper right", fontsize=fontsize, ncol=columns)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    if isinstance(target, Path):
        _save(plt, fig, target)
    else:
        fig.savefig(target, dpi=120, format="png")
        plt.close(fig)


def _save(plt, fig, path: Path, option: str = "--out") -> None:
    """Write the figure as PNG to ``path`` whole (``spikekal.files.write_file``)."""
    import io

    from spikekal.files import write_file

    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=120, format="png")
    plt.close(fig)
    write_file(path, buffer.getvalue(), option)


def scaling_figure(study, path) -> Path:
    """Cycles per step after the teacher phase over n (log-log): the KF and Spike-Kal per
    adaptation gate, with the MACs counted (dashed, right axis)."""
    plt = pyplot()
    n = [p.n for p in study.points]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    twin = ax.twinx()
    series = [("KF", [p.kf.cycles for p in study.points], [p.kf_macs for p in study.points])]
    names = {"seen": "Spike-Kal (gains seen within one step adapted)",
             "all": "Spike-Kal (every gain adapted)"}
    for gate in study.gates:
        series.append((names[gate], [p.spikekal[gate].cost.cycles for p in study.points],
                       [p.spikekal[gate].macs for p in study.points]))
    for (label, cycles, macs), color in zip(series, ("k", "tab:blue", "tab:orange"),
                                            strict=False):
        ax.plot(n, cycles, "o-", color=color, label=f"{label}: cycles")
        twin.plot(n, macs, "--", color=color, lw=0.8)
    for axis in (ax, twin):
        axis.set_xscale("log")
        axis.set_yscale("log")
    ax.set_xticks(n, [str(v) for v in n])
    ax.set_xticks([], minor=True)                    # no 3 x 10^0 between the sizes
    ax.set_xlabel("states n (a chain of n/2 masses)")
    ax.set_ylabel("cycles per step after training (ISS)")
    twin.set_ylabel("multiply-accumulates per step (dashed)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    _save(plt, fig, Path(path), "--plot")
    return Path(path)
