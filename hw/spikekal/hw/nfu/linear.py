"""The Spike-Kal filter step of the 14-neuron ``linear`` network as NFU operations, and its cycles.

Layout as in docs/isa.md: neurons 0-5 are the inputs, 6-13 the outputs (the gain K),
layer 0 = inputs -> outputs with weights in synapse rows 0-5, columns 0-7. A filter
step injects the six input currents, runs T ticks of ``nfu.tick / nfu.prop /
nfu.elig``, reads the eight decoder traces and, in training, applies eight rewards.
``python -m spikekal.hw.nfu.linear`` prints cycles per tick against LANES, from the
latency model and measured on the gateware.
"""
from __future__ import annotations

import argparse
import random
from dataclasses import replace

from spikekal.hw.nfu.testbench import run_differential
from spikekal.nfu.random_ops import Operation, op
from spikekal.nfu import latency
from spikekal.nfu.config import LANES, NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import LAYER_BASE, index_of

INPUTS, OUTPUTS = 6, 8
NEURONS = INPUTS + OUTPUTS
INPUT_MASK = (1 << INPUTS) - 1

# Fixed-point constants of the demonstration network (1.0 = 2^12 in V and I); decay shifts
# follow spikekal.models.config (membrane 3, current 2, traces 2, eligibility 6).
SETTINGS = {"K_V": 3, "K_I": 2, "K_IV": 0, "K_TR": 2, "K_DEC": 3, "K_E": 6, "V_TH": 1 << 12,
            "V_RESET": 0, "V_REST": 0, "A_TR": 1 << 10, "A_DEC": 1 << 10, "A_PLUS": 16,
            "A_MINUS": 16, "E_SHIFT": 4, "LR_SHIFT": 8}


def tick_cycles(lanes: int, input_spikes: int) -> int:
    """NFU cycles of one tick: tick all 14 neurons, propagate the input spikes, eligibilities."""
    return (latency.tick(lanes, NEURONS) + latency.prop(lanes, OUTPUTS, input_spikes)
            + latency.elig(lanes, INPUTS, OUTPUTS))


def setup_ops(seed: int = 1) -> list[Operation]:
    """Configuration once: layer 0 descriptor, neuron and learning constants, random weights."""
    rng = random.Random(seed)
    ops = [op("nfu.cfgw", rs1=v, imm=LAYER_BASE + k)
           for k, v in enumerate((0, INPUTS, INPUTS, OUTPUTS, 0))]
    ops += [op("nfu.cfgw", rs1=v, imm=index_of(name)) for name, v in SETTINGS.items()]
    ops += [op("nfu.set.w", rs1=row * NFUConfig().syn_cols + col, rs2=rng.randint(0, 1 << 11))
            for row in range(INPUTS) for col in range(OUTPUTS)]
    return ops


def filter_step(golden: NFUModel, inputs, rewards,
                ticks: int) -> tuple[list[Operation], list[int]]:
    """Operations of one filter step, executed on ``golden`` as they are made (each prop's
    mask is the preceding tick's result); returns them and the input spikes of each tick."""
    ops, spikes = [], []

    def run(operation):
        ops.append(operation)
        return golden.execute(operation.instr, operation.word, operation.rs1, operation.rs2)[0]

    for neuron, value in enumerate(inputs):
        run(op("nfu.inject", neuron, value))
    for _ in range(ticks):
        mask = run(op("nfu.tick", 0, NEURONS, rd=10))
        run(op("nfu.prop", 0, mask))
        run(op("nfu.elig", 0))
        spikes.append((mask & INPUT_MASK).bit_count())
    for j in range(OUTPUTS):
        run(op("nfu.get.dec", INPUTS + j, rd=11))
    for j, value in enumerate(rewards or ()):
        run(op("nfu.reward", j << 8, value))
    return ops, spikes


def workload(config: NFUConfig, steps: int, ticks: int, seed: int = 1):
    """Operations of ``steps`` training filter steps with random inputs and rewards,
    and the input spike count of every tick."""
    rng = random.Random(seed)
    golden = NFUModel(config)
    ops = setup_ops(seed)
    for operation in ops:
        golden.execute(operation.instr, operation.word, operation.rs1, operation.rs2)
    spikes = []
    for _ in range(steps):
        inputs = [rng.randint(0, 3 << 12) for _ in range(INPUTS)]
        rewards = [rng.randint(-(1 << 12), 1 << 12) for _ in range(OUTPUTS)]
        step_ops, step_spikes = filter_step(golden, inputs, rewards, ticks)
        ops += step_ops
        spikes += step_spikes
    return ops, spikes


def measured_tick_cycles(config: NFUConfig, steps: int = 2, ticks: int = 8, seed: int = 1):
    """Run the workload on the gateware (checked against the golden model after every
    operation); return [(input spikes, measured cycles of tick + prop + elig)] per tick."""
    ops, spikes = workload(config, steps, ticks, seed)
    results = run_differential(config, ops, seed=f"linear-{seed}")
    measured = []
    for operation, (_, cycles) in zip(ops, results, strict=True):
        if operation.instr.name == "nfu.tick":
            measured.append(cycles)
        elif operation.instr.name in ("nfu.prop", "nfu.elig"):
            measured[-1] += cycles
    return list(zip(spikes, measured, strict=True))


def main(argv=None) -> int:
    """Print cycles per tick of the linear network vs LANES: model and gateware measurement."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--steps", type=int, default=2, help="filter steps simulated per LANES")
    args = parser.parse_args(argv)
    print("| LANES | model, 0 input spikes | per extra input spike | model, 6 spikes | "
          "simulated ticks | mean input spikes | mean cycles/tick (sim) | model at those spikes |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for lanes in LANES:
        pairs = measured_tick_cycles(replace(NFUConfig(), lanes=lanes), steps=args.steps)
        model = [tick_cycles(lanes, s) for s, _ in pairs]
        sim = [c for _, c in pairs]
        if sim != model:
            raise SystemExit(f"LANES {lanes}: simulated cycles {sim} differ from model {model}")
        mean_s = sum(s for s, _ in pairs) / len(pairs)
        per_spike = tick_cycles(lanes, 1) - tick_cycles(lanes, 0)
        print(f"| {lanes} | {tick_cycles(lanes, 0)} | {per_spike} | {tick_cycles(lanes, 6)} "
              f"| {len(pairs)} | {mean_s:.2f} | "
              f"{sum(sim) / len(sim):.2f} | {sum(model) / len(model):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
