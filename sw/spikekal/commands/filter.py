"""``spikekal filter FILE.csv``: every method that needs no true noise, on a user's
observations (``spikekal.api.filter_observations``; the CSV's form is in
``spikekal.models.observations``), with a tracking model (constant velocity or
acceleration, or the one the data prefer), the Lorenz or a model file's model
(``--model``). For a track it prints what the front end found (docs/real-tracks.md): the
noise and model estimated, the fit check, the gated outliers and their times, and the
raw measurements' row beside the methods'. There is no oracle row: the true noise of
user data is unknown.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from spikekal.files import STDIO
from spikekal.models.observations import MODELS, check_options

HELP = "filter a CSV of observations (optional true_* columns) with every method"
PROGRESS_SECONDS = 10.0      # a long run's status line at most this often
SHOWN_OUTLIERS = 20          # the gated outliers' times printed, at most


def add_arguments(parser) -> None:
    parser.add_argument("file", help="CSV file with a header row")
    parser.add_argument("--dt", type=float, help="time step in s (default: from the t column)")
    parser.add_argument("--model", default="auto", metavar="{auto,cv,ca,lorenz,FILE.toml}",
                        help="state model: constant velocity or acceleration, auto (default: "
                             "the one the data's likelihood prefers), Lorenz (X1 observed) "
                             "or a model file (docs/models.md: its observation columns, Q, R, "
                             "x0, P0)")
    parser.add_argument("--q", type=float, help="process-noise level the filters assume")
    parser.add_argument("--r", type=float, help="observation-noise std the filters assume (> 0)")
    parser.add_argument("--out", help="write the estimates to this CSV file ('-': standard "
                        "output, the report then goes to standard error)")


def run_command(args) -> int:
    from spikekal.api import filter_observations
    from spikekal.files import Outputs
    from spikekal.models.observations import write_estimates

    check_options(args.dt, args.q, args.r)
    model_file = args.model not in MODELS
    with Outputs(inputs=[args.file] + ([args.model] if model_file else [])) as outputs:
        out = (outputs.add("--out", args.out, "w", newline="")
               if args.out is not None else None)
        report = sys.stderr if args.out == STDIO else sys.stdout   # the CSV takes stdout
        result = filter_observations(args.file, model=args.model, dt=args.dt, q=args.q,
                                     r=args.r, progress=_FilterProgress())
        for warning in result.warnings:
            print(f"spikekal filter: warning: {warning}", file=sys.stderr)
        scenario, track = result.scenario, result.track
        if track is None:
            noise = ", ".join(f"{k} {scenario.params[k]:.4g}" for k in ("q", "r")
                              if isinstance(scenario.params.get(k), float))
            noise = ", filters' " + noise if noise else ""
            print(f"{args.file}: {scenario.T} steps, dt {scenario.dt:g} s, model "
                  f"{scenario.name if model_file else args.model}{noise}", file=report)
        else:
            _print_track(args.file, track, scenario, report)
        if scenario.truth is not None:
            _print_errors(result, report)
        if out is not None:
            origin = np.zeros(scenario.m) if track is None else track.origin
            write_estimates(out.file, scenario.times, scenario.state_names,
                            {name: (e.neurons, _uncentred(e.x, origin))
                             for name, e in result.methods.items()})
            print(f"wrote {args.out}", file=report)
        else:
            print("(use --out FILE.csv to save the estimates)", file=report)
    return 0


class _FilterProgress:
    """A status line on stderr for a long run (none for one that ends within
    PROGRESS_SECONDS): the method, the steps done, the time so far."""

    def __init__(self):
        self.start = self.last = time.monotonic()

    def __call__(self, method: str, done: int, steps: int) -> None:
        now = time.monotonic()
        if now - self.last >= PROGRESS_SECONDS:
            self.last = now
            print(f"spikekal filter: {method}, step {done} of {steps} "
                  f"({now - self.start:.0f} s)", file=sys.stderr, flush=True)


def _uncentred(x: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Estimates with the positions moved back from the first fix's frame."""
    x = x.copy()
    x[:, :len(origin)] += origin
    return x


def _print_track(path, track, scenario, report) -> None:
    """What the front end found: steps, model, noise, the fit check, the outliers."""
    grid = track.grid
    missed = grid.steps - len(grid.slots)
    gaps = f" ({missed} missed frames between the rows)" if missed else ""
    q = " / ".join(f"{v:.4g}" for v in track.q)
    r = " / ".join(f"{v:.4g}" for v in track.r)
    print(f"{path}: {scenario.T} steps, dt {scenario.dt:g} s{gaps}, model {track.model}, "
          f"q {q}, r {r}", file=report)
    if track.fit is not None:
        likelihoods = ", ".join(f"{name} {value:.6g}"
                                for name, value in track.fit.candidates.items())
        print(f"  noise by maximum likelihood over the innovations, per axis (q: white-noise "
              f"{'acceleration' if track.model == 'cv' else 'jerk'} density, r: observation "
              f"std); log-likelihood {likelihoods}", file=report)
    print(f"  fit: {track.check.summary()}", file=report)
    steps = track.outlier_steps
    if steps:
        times = ", ".join(f"{step * grid.dt if scenario.times is None else scenario.times[step]:g}"
                          for step in steps[:SHOWN_OUTLIERS])
        more = len(steps) - SHOWN_OUTLIERS
        print(f"  gated {len(steps)} outliers (NIS above {track.gated.threshold:.3g}), left "
              f"out as missed frames, at t = {times} s"
              + (f" and {more} more" if more > 0 else ""), file=report)
    else:
        print("  no outliers gated", file=report)
    _print_teacher(scenario, report)


def _print_teacher(scenario, report) -> None:
    """The steps Spike-Kal learns from its teacher in (``NetworkConfig.teacher_phase``) and
    its gap classes (``gap_classes``)."""
    from spikekal.models.config import config_for

    config = config_for(scenario)
    end = config.teacher_end(scenario.observed)
    counted = "observations" if config.teacher_phase == "observations" else "steps"
    if end is None:
        span = "the whole run, which ends first"
    else:
        times = (np.arange(scenario.T) * scenario.dt if scenario.times is None
                 else scenario.times)
        span = f"steps 0-{end - 1}, t = {times[0]:g}-{times[end - 1]:g} s"
    classes = f"; {config.gap_classes} gap classes" if config.gap_classes > 1 else ""
    print(f"  Spike-Kal's teacher phase: the first {config.n_train} {counted} ({span}"
          f"{classes})", file=report)


def _print_errors(result, report) -> None:
    """The MSE table: for a track the raw measurements first, then every method."""
    from spikekal.api.filtering import MEASUREMENTS

    states = result.scenario.reported_names
    print(f"{'Method':26s}{'Neurons':>8s}" + "".join(f"{'MSE ' + s:>14s}" for s in states),
          file=report)
    for name, mse in result.mse().items():
        neurons = result.methods[name].neurons if name in result.methods else None
        blank = "-" if name == MEASUREMENTS else "diverged"
        cells = "".join(f"{v:14.4g}" if np.isfinite(v) else f"{blank:>14s}" for v in mse)
        print(f"{name:26s}{'-' if neurons is None else neurons:>8}" + cells, file=report)
