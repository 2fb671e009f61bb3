"""Cycles per filter step on the machine, the figures of ``spikekal bench run``.

Each figure comes from one firmware run on the ISS, whose timing model is exact against
the RTL (tests/hw), checked bit for bit against the golden model on the way. The
firmware marks the start of every step (``fx_step``) and the network's part of it
(``fx_network_begin`` .. ``fx_network_end``: coding the inputs, the NFU ticks and
the decoder reads), so the commit trace's cycle column cuts a run into steps and parts.
The steps after the teacher phase are what a trained filter costs; the KF/EKF is the
teacher alone (``--variant kf``). The mean is over a whole number of the adaptation's
periods (``pem_every`` steps: one step in D also takes the block steps), and the dearest
single step is reported beside it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from spikekal.errors import UserError

AFTER = 32                          # steps measured after the teacher phase (4 x pem_every)
LANES = (1, 2, 4, 8)


@dataclass
class StepCost:
    """Mean cycles (and instructions) per step over the measured steps, and the network's part."""

    cycles: float
    instructions: float
    worst: float                    # the dearest single step
    network: float                  # cycles from fx_network_begin to fx_network_end (0 for kf)
    adaptation: float               # cycles in the teacher-free adaptation (both of its parts)


PARTS = {"network": ("network",), "adaptation": ("adaptation",)}
"""A part of the step: the marked regions (``fx_<region>_begin`` .. ``_end``) it covers."""


def _addresses(firmware) -> dict[str, int]:
    return {s.name: s.value for s in firmware.linked.symbols if s.name.startswith("fx_")}


def step_cost(scenario, *, variant: str = "spikekal", lanes: int = 1, no_nfu: bool = False,
              after: int = AFTER) -> StepCost:
    """The cost of the last ``after`` of ``n_train + after`` steps of ``scenario``."""
    from spikekal.filters.spikekal import config_for
    from spikekal.runner import run_on_machine

    steps = config_for(scenario).n_train + after + 1      # the last step has no successor
    run = run_on_machine(scenario, lanes=lanes, steps=steps, no_nfu=no_nfu, variant=variant,
                         trace=True)
    if not run.equal:
        raise UserError(f"{scenario.name}: the machine differs from the golden model "
                        f"({run.divergence}); no cost figures from a wrong run")
    at = _addresses(run.firmware)
    assert run.rows is not None, "run with trace=True"
    pc = np.array([r[0] for r in run.rows], dtype=np.int64)
    cycle = np.array([r[-1] for r in run.rows], dtype=np.int64)
    starts = np.flatnonzero(pc == at["fx_step"])
    if len(starts) != steps:
        raise RuntimeError(f"found {len(starts)} step starts in the trace, expected {steps}")
    a, b = starts[-after - 1], starts[-1]      # the steps n_train .. n_train + after - 1
    parts = {}
    for part, regions in PARTS.items():
        total = 0
        for region in regions:
            if f"fx_{region}_begin" not in at:
                continue
            begin = [i for i in np.flatnonzero(pc == at[f"fx_{region}_begin"]) if a <= i < b]
            end = [i for i in np.flatnonzero(pc == at[f"fx_{region}_end"]) if a <= i < b]
            total += int(np.sum(cycle[end]) - np.sum(cycle[begin]))
        parts[part] = total / after
    each = np.diff(cycle[starts[-after - 1:]])        # the cycles of each measured step
    return StepCost(float(cycle[b] - cycle[a]) / after, float(b - a) / after,
                    float(each.max()), **parts)


def bench_costs(scenarios=("linear", "lorenz", "uav"), axes=(1, 2, 3), lanes=LANES,
                after: int = AFTER, progress=None) -> dict:
    """Every figure of ``spikekal bench run`` as a JSON-ready dict: per scenario the
    Spike-Kal step at each LANES, with the network in software, and the KF/EKF step;
    the scaling of linear over 1-3 axes of motion."""
    from spikekal.scenarios import make

    say = progress or (lambda text: None)
    out: dict[str, Any] = {"after_steps": after, "scenarios": {}, "scaling": []}
    for name in scenarios:
        sc = make(name, 0)
        say(f"{name}: Spike-Kal at LANES {', '.join(map(str, lanes))}, --no-nfu, KF/EKF")
        row = {"n": sc.n, "m": sc.m,
               "lanes": {str(lane): vars(step_cost(sc, lanes=lane, after=after)) for lane in lanes},
               "no_nfu": vars(step_cost(sc, no_nfu=True, after=after)),
               "kf": vars(step_cost(sc, variant="kf", after=after))}
        out["scenarios"][name] = row
    for a in axes:
        sc = make("linear", 0, axes=a)
        say(f"scaling: linear with {a} axes (n = {sc.n})")
        out["scaling"].append({"axes": a, "n": sc.n, "m": sc.m,
                               "spikekal": vars(step_cost(sc, after=after)),
                               "kf": vars(step_cost(sc, variant="kf", after=after))})
    return out


def full_run_seconds(repeat: int, scenario: str = "linear") -> list[float]:
    """Wall seconds of ``spikekal run linear`` on the ISS (compile, golden, ISS, compare)."""
    from spikekal.runner import run_on_machine
    from spikekal.scenarios import make

    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        run = run_on_machine(make(scenario, 0))
        times.append(time.perf_counter() - started)
        if not run.equal:
            raise UserError(f"{scenario}: the machine differs from the golden model")
    return times


def report(figures: dict) -> str:
    """The tables of ``spikekal bench run``."""
    lanes = list(next(iter(figures["scenarios"].values()))["lanes"])
    lines = [f"cycles per filter step after the teacher phase (mean of {figures['after_steps']} "
             "steps, seed 0; the ISS's timing model, equal to the RTL's)", ""]
    head = (f"{'scenario':<10}" + "".join(f"{'L' + k:>8}" for k in lanes)
            + f"{'no NFU':>9}{'KF/EKF':>9}{'vs KF':>7}{'dearest':>9}{'KF/EKF':>8}")
    lines += [head]
    for name, row in figures["scenarios"].items():
        one, kf = row["lanes"]["1"], row["kf"]
        lines.append(f"{name:<10}" + "".join(f"{row['lanes'][k]['cycles']:8.0f}" for k in lanes)
                     + f"{row['no_nfu']['cycles']:9.0f}{kf['cycles']:9.0f}"
                     f"{one['cycles'] / kf['cycles']:6.2f}x{one['worst']:9.0f}{kf['worst']:8.0f}")
    lines += ["", "dearest: the most cycles of any one of those steps (LANES 1), beside the "
              "KF/EKF's"]
    lines += ["", "the step's parts (cycles), LANES 1: network = coding, ticks, decoder reads "
              "on the "
              "NFU; adaptation = the teacher-free prediction-error method", "",
              f"{'scenario':<10}{'network':>9}{'no NFU':>9}{'NFU gain':>10}{'adaptation':>12}"
              f"{'rest':>7}"]
    for name, row in figures["scenarios"].items():
        one, soft = row["lanes"]["1"], row["no_nfu"]
        rest = one["cycles"] - one["network"] - one["adaptation"]
        lines.append(f"{name:<10}{one['network']:9.0f}{soft['network']:9.0f}"
                     f"{soft['network'] / one['network']:9.1f}x"
                     f"{one['adaptation']:12.0f}{rest:7.0f}")
    from spikekal.hw import fmax

    lines += fmax.bench_lines(figures)
    lines += ["", "scaling: linear (constant velocity) in 1-3 axes, LANES 1", "",
              f"{'axes':<6}{'n':>3}{'m':>3}{'Spike-Kal':>11}{'KF':>8}{'ratio':>8}"
              f"{'without adaptation':>20}"]
    for row in figures["scaling"]:
        sk, kf = row["spikekal"], row["kf"]
        lines.append(f"{row['axes']:<6}{row['n']:3d}{row['m']:3d}{sk['cycles']:11.0f}"
                     f"{kf['cycles']:8.0f}{sk['cycles'] / kf['cycles']:7.2f}x"
                     f"{sk['cycles'] - sk['adaptation']:20.0f}")
    return "\n".join(lines)


def bench_run(args):
    """``spikekal bench run``: the cost tables, then the full-run wall time as samples."""
    figures = bench_costs(progress=lambda text: print(f"bench run: {text}", flush=True))
    times = full_run_seconds(args.repeat)
    figures["full_linear_run_seconds"] = times
    print(report(figures))
    if getattr(args, "out", None):
        import json

        from spikekal.files import write_file

        write_file(args.out, json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.out}")
    return [("spikekal run linear (3000 steps, ISS)", "s", times)]
