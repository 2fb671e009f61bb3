"""The instruction-set simulator: RV32IM + Zicsr counters + the NFU, fast pure Python.

``Machine`` holds the state, ``run`` executes it and returns an ``Outcome``;
``TimingModel`` predicts cycles. See docs/iss.md.
"""
from spikekal.engines.iss.machine import DEFAULT_RAM_SIZE, HOST_BASE, RAM_BASE, Machine
from spikekal.machine.outcome import STATUS, Cause, Halt, Illegal, Outcome, Reason
from spikekal.engines.iss.run import DEFAULT_MAX_INSNS, run
from spikekal.engines.iss.timing import DEFAULT_TIMING, TimingModel

__all__ = ["DEFAULT_MAX_INSNS", "DEFAULT_RAM_SIZE", "DEFAULT_TIMING", "HOST_BASE", "RAM_BASE",
           "STATUS", "Cause", "Halt", "Illegal", "Machine", "Outcome", "Reason", "TimingModel",
           "run"]
