"""Cost of one golden NFU operation on the 14-neuron Spike-Kal network, in microseconds.

``python -m spikekal.nfu.bench [--repeat N]`` prints, per operation, the best
of N timeit rounds through ``NFU.execute`` (what the ISS calls). The network is
the one of the docs/isa.md tick example: 6 inputs driven by a bias, 8 outputs,
layer 0 with random weights, so ticks carry a realistic mix of spikes.
"""
from __future__ import annotations

import argparse
import timeit

import numpy as np

from spikekal.measurement import Measurement
from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.config import W

ROUND = 5000
# The benchmarks' neuron and STDP constants (Spike-Kal-like decays, threshold and
# amplitudes), shared by every benchmark network so their figures are comparable.
BENCH_REGISTERS = {"K_V": 3, "K_I": 2, "K_TR": 2, "K_DEC": 4, "K_E": 3, "V_TH": 1000,
                   "A_TR": 100, "A_DEC": 64, "A_PLUS": 3, "A_MINUS": 2, "E_SHIFT": 2}


def spikekal_network(lanes: int = 1, seed: int = 1) -> NFUModel:
    """A configured 6 -> 8 network, warmed up by 20 ticks so traces and spikes are non-trivial."""
    nfu = NFUModel(NFUConfig(lanes=lanes))
    nfu.configure(**BENCH_REGISTERS, LR_SHIFT=4)
    nfu.set_layer(0, 0, 6, 6, 8, 0)
    for n in range(6):
        nfu.inject(n, 300 + 50 * n)
    rng = np.random.default_rng(seed)
    nfu.state.synapses[W, :6, :8] = rng.integers(-500, 800, (6, 8))
    for _ in range(20):
        mask, _ = nfu.tick(0, 14)
        nfu.prop(0, mask)
        nfu.elig(0)
    return nfu


CASES = (  # mnemonic, rs1, rs2, imm
    ("nfu.tick", 0, 14, 0),
    ("nfu.prop", 0, 0b101101, 0),
    ("nfu.elig", 0, 0, 0),
    ("nfu.reward", 3 << 8, 1000, 0),
    ("nfu.inject", 3, 1234, 0),
    ("nfu.get.dec", 7, 0, 0),
    ("nfu.set.w", 5, 77, 0),
    ("nfu.cfgw", 1000, 0, 16),
)


def measure(repeat: int = 5) -> list[tuple[str, float]]:
    """(mnemonic, best microseconds per execute call) for every case."""
    nfu = spikekal_network()
    out = []
    for name, rs1, rs2, imm in CASES:
        instr = BY_NAME[name]
        word = encode(instr, 10, 11, 12, imm)
        state = nfu.state.copy()
        def one(instr=instr, word=word, rs1=rs1, rs2=rs2):
            nfu.execute(instr, word, rs1, rs2)
        best = min(timeit.repeat(one, number=ROUND, repeat=repeat))
        nfu.state = state
        out.append((name, best / ROUND * 1e6))
    return out


def bench_nfu(repeat: int = 5) -> list[Measurement]:
    """Microseconds per golden NFU operation, one sample per repetition (``spikekal bench
    nfu``), so the spread shows next to the ISS figures."""
    runs = [measure(1) for _ in range(repeat)]
    return [Measurement(name, "us/op", [run[k][1] for run in runs])
            for k, (name, _) in enumerate(runs[0])]


def main(argv: list[str] | None = None) -> int:
    """Print the per-operation costs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timeit rounds (best is shown)")
    args = parser.parse_args(argv)
    for name, micros in measure(args.repeat):
        print(f"  {name:12s} {micros:6.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
