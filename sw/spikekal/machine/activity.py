"""The activity counts of a run, by name: what the energy model prices (docs/energy.md).

The ISS counts them (``spikekal.engines.iss.activity``, the NFU's part by
``spikekal.nfu.activity``) and the RTL's observer (``spikekal.hw.activity``) counts the
same events from the gateware; a test holds the two equal.
"""
from __future__ import annotations

from spikekal.isa.table import INSTRUCTIONS, NFU_OPS

UNITS = tuple(dict.fromkeys(i.unit for i in INSTRUCTIONS))
CORE_EVENTS = ("cycles", "fetch", "rf_read", "rf_write", "ram_load", "ram_store", "host_store",
               "branch_taken", *(f"insn.{unit}" for unit in UNITS),
               *(f"nfu.{op}" for op in NFU_OPS))
"""The core's counts: cycles; RAM fetches, register-file reads and writes, RAM data reads
and writes, host-device stores; taken branches; retired instructions by the table's
unit; NFU instructions by operation."""
NFU_EVENTS = ("nfu_busy", "neuron_read", "pre_read", "synapse_read", "neuron_write",
              "pre_write", "synapse_write", "neuron_update", "spike", "sop", "elig_update",
              "weight_update")
"""The NFU's counts (their meaning: ``spikekal.nfu.activity``)."""
EVENTS = CORE_EVENTS + NFU_EVENTS
"""Every count, in report order."""
