"""The instruction-set simulator: RV32IM + Zicsr counters + the NFU, fast pure Python.

``Machine`` holds the state, ``run`` executes it and returns an ``Outcome``;
``TimingModel`` predicts cycles. See docs/iss.md.
"""
from spikekal.engines.iss.machine import Machine
from spikekal.engines.iss.run import run
from spikekal.engines.iss.timing import DEFAULT_TIMING, TimingModel

__all__ = ["DEFAULT_TIMING", "Machine", "TimingModel", "run"]
