"""Spike-Kal's cost against the KF's on coupled models of growing size: the chain family
(``spikekal.models.chain``, n = 2..16), the job of ``spikekal bench scaling``.

Per size: the cycles per step after the teacher phase on the ISS (exact against the
RTL; mean and dearest of ``after`` steps, ``api.bench.step_cost``) of the KF alone and
of Spike-Kal, the multiply-accumulates and divisions counted from the algorithm
(``analysis.opcount``), and the accuracy: the MSE of the fixed-point Spike-Kal (what
the machine computes, bit for bit) and of the mismatched KF over the last quarter of
``steps``-step runs on seeds 0..seeds-1, each state's over the oracle KF's (the true Q
and R). Spike-Kal runs with the model's configuration, whose adaptation moves the gains
of the states the innovation sees within one step (``gate`` ``seen``), and with every
gain element adapted (``all``): the first is the cheap one, the second what a coupled
model's interior needs. The log-log slope of each cost is fitted over the sizes with
two observations (n >= 4).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from spikekal.api.bench import AFTER, StepCost, step_cost
from spikekal.models.chain import SIZES, chain_model

GATES = ("seen", "all")
FIT_FROM = 4                # the slopes: the sizes with two observed masses


@dataclass
class Accuracy:
    """MSE over the oracle's, per state, averaged over the positions and over every
    state, and the worst state's (over the seeds: each state's MSE averaged first)."""

    positions: float
    states: float
    worst: float


@dataclass
class SpikeKalPoint:
    """Spike-Kal at one size, with one adaptation gate."""

    adapted: int                     # gain elements the adaptation moves
    cost: StepCost
    macs: float
    divisions: float
    accuracy: Accuracy


@dataclass
class ScalingPoint:
    """One size of the family: the KF's figures and Spike-Kal's per gate."""

    n: int
    m: int
    kf: StepCost
    kf_macs: float
    kf_divisions: float
    kf_accuracy: Accuracy
    spikekal: dict[str, SpikeKalPoint] = field(default_factory=dict)


@dataclass
class Scaling:
    """The study: one point per size, and how it was measured."""

    points: list[ScalingPoint]
    seeds: int
    steps: int
    after_steps: int

    def slope(self, values: Callable[[ScalingPoint], float]) -> float:
        """The least-squares slope of log(value) over log(n), sizes n >= FIT_FROM."""
        kept = [p for p in self.points if p.n >= FIT_FROM]
        if len(kept) < 2:
            return math.nan
        x = np.log([p.n for p in kept])
        y = np.log([values(p) for p in kept])
        return float(np.polyfit(x, y, 1)[0])

    def slopes(self) -> dict[str, float]:
        """The exponent of each cost: KF and Spike-Kal (per gate) cycles and MACs, and
        Spike-Kal's adaptation part of the cycles."""
        out = {"KF cycles": self.slope(lambda p: p.kf.cycles),
               "KF MACs": self.slope(lambda p: p.kf_macs)}
        for gate in self.gates:
            out[f"Spike-Kal ({gate}) cycles"] = self.slope(_cycles_of(gate))
            out[f"Spike-Kal ({gate}) MACs"] = self.slope(_macs_of(gate))
            out[f"Spike-Kal ({gate}) adaptation cycles"] = self.slope(_adaptation_of(gate))
        return out

    @property
    def gates(self) -> list[str]:
        return list(self.points[0].spikekal) if self.points else []

    def crossover(self, gate: str) -> int | None:
        """The smallest n from which Spike-Kal's mean step is below the KF's at every
        larger size of the study (None: at no size)."""
        below = [p.spikekal[gate].cost.cycles < p.kf.cycles for p in self.points]
        for i in range(len(below)):
            if all(below[i:]):
                return self.points[i].n
        return None

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["slopes"] = self.slopes()
        data["crossover"] = {gate: self.crossover(gate) for gate in self.gates}
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Scaling:
        """The study ``to_json`` wrote (``bench scaling --out``); its slopes and crossover
        are derived again from the points."""
        def point(p: dict[str, Any]) -> ScalingPoint:
            spikekal = {gate: SpikeKalPoint(s["adapted"], StepCost(**s["cost"]), s["macs"],
                                            s["divisions"], Accuracy(**s["accuracy"]))
                        for gate, s in p["spikekal"].items()}
            return ScalingPoint(p["n"], p["m"], StepCost(**p["kf"]), p["kf_macs"],
                                p["kf_divisions"], Accuracy(**p["kf_accuracy"]), spikekal)

        return cls([point(p) for p in data["points"]], data["seeds"], data["steps"],
                   data["after_steps"])


def scaling_study(sizes=SIZES, gates=GATES, seeds: int = 3, steps: int = 6000,
                  after: int = AFTER,
                  progress: Callable[[str], None] | None = None) -> Scaling:
    """The study over the chain sizes ``sizes`` (docs above); ``progress(line)`` hears
    each stage."""
    from spikekal.analysis.opcount import KalmanCost, spikekal_step
    from spikekal.models.config import config_for
    from spikekal.models.scenarios.simulation import simulate

    say = progress or (lambda text: None)
    out = Scaling([], seeds, steps, after)
    for n in sizes:
        model = chain_model(n)
        scenario = simulate(model, 0)
        base = config_for(scenario)
        say(f"chain{n}: the KF on the ISS")
        point = ScalingPoint(
            n, scenario.m, step_cost(scenario, variant="kf", after=after),
            *_ops(KalmanCost(scenario, base.gain_elements).step()),
            _accuracy(model, seeds, steps, None))
        for gate in gates:
            cfg = base if gate == "seen" else base.with_(adapted_elements=base.gain_elements)
            say(f"chain{n}: Spike-Kal ({gate}: {len(cfg.adapted_elements)} gains adapted) "
                "on the ISS and its accuracy")
            point.spikekal[gate] = SpikeKalPoint(
                len(cfg.adapted_elements), step_cost(scenario, after=after, config=cfg),
                *_ops(spikekal_step(scenario, cfg, training=False)),
                _accuracy(model, seeds, steps, gate))
        out.points.append(point)
    return out


def _cycles_of(gate: str) -> Callable[[ScalingPoint], float]:
    return lambda p: p.spikekal[gate].cost.cycles


def _adaptation_of(gate: str) -> Callable[[ScalingPoint], float]:
    return lambda p: p.spikekal[gate].cost.adaptation


def _macs_of(gate: str) -> Callable[[ScalingPoint], float]:
    return lambda p: p.spikekal[gate].macs


def _ops(cost: dict) -> tuple[float, float]:
    return float(cost["macs"]), float(cost["divisions"])


def _accuracy(model, seeds: int, steps: int, gate: str | None) -> Accuracy:
    """The KF's (gate None) or the fixed-point Spike-Kal's MSE over the oracle's, over
    the last quarter of ``steps`` steps of seeds 0..seeds-1."""
    from spikekal.models.config import config_for
    from spikekal.models.filters.base import run_filter
    from spikekal.models.filters.kalman import make_kf, make_oracle
    from spikekal.models.fixedpoint.golden import build_program, run_golden
    from spikekal.models.scenarios.simulation import simulate

    ours, oracle = [], []
    for seed in range(seeds):
        scenario = simulate(model, seed, steps=steps)
        last = slice(3 * steps // 4, None)
        if gate is None:
            x = run_filter(make_kf(scenario), scenario)[0]
        else:
            cfg = config_for(scenario)
            if gate == "all":
                cfg = cfg.with_(adapted_elements=cfg.gain_elements)
            x = run_golden(build_program(scenario, cfg)).x
        assert scenario.truth is not None, "a simulated run has its truth"
        truth = scenario.truth[last]
        ours.append(np.mean((x[last] - truth) ** 2, axis=0))
        oracle.append(np.mean((run_filter(make_oracle(scenario), scenario)[0][last]
                               - truth) ** 2, axis=0))
    ratio = np.mean(ours, axis=0) / np.mean(oracle, axis=0)
    positions = ratio[: model.n // 2]
    return Accuracy(float(positions.mean()), float(ratio.mean()), float(ratio.max()))
