"""What one NFU instruction does to the unit's memories and datapaths, counted.

The NFU's part of the activity counts of the energy model (docs/energy.md): the ISS
calls ``count`` after the golden model executed an instruction, the RTL's observer
(``spikekal.hw.activity``) counts the same events from the gateware's memory ports,
and a test holds the two equal. The counts follow the golden semantics (which
neurons and synapses an operation touches, after the range rules of docs/isa.md)
and, for the memory reads, the gateware's read policy (docs/hardware.md, "Memories"):
a read is enabled only where its data are used, on every bank at once: each step an
operation issues reads the memories of ``STEP_READS`` (the steps are its latency less
its ``latency.OVERHEAD``), and a get reads its memory in SETUP.

Events (each a count over a run):

- ``nfu_busy``: cycles the unit is busy (the operations' latencies);
- ``neuron_read``, ``pre_read``, ``synapse_read``: rows read from a bank of the neuron
  memory, of its presynaptic copy, of the synapse memory;
- ``neuron_write``, ``pre_write``, ``synapse_write``: rows written (any field);
- ``neuron_update``: neurons a tick advanced (one LIF update each);
- ``spike``: neurons that fired in a tick;
- ``sop``: synaptic operations, the weights a prop added into a post neuron's current
  (spikes x post);
- ``elig_update``: eligibility traces an elig updated (pre x post);
- ``weight_update``: weights a reward updated (the pre rows of one post column).
"""
from __future__ import annotations

from spikekal.isa.table import NEURON_FIELDS
from spikekal.machine.words import WORD_MASK
from spikekal.nfu.config import MASK_BITS, SPK, TR
from spikekal.nfu.latency import OVERHEAD

# the memories each step of an operation reads, on every bank
STEP_READS = {"tick": ("neuron_read",), "prop": ("neuron_read", "synapse_read"),
              "elig": ("neuron_read", "pre_read", "synapse_read"),
              "reward": ("synapse_read",)}
# the memory a get reads in SETUP, on every bank
SETUP_READS = {"get_n": "neuron_read", "get_s": "synapse_read"}


def count(nfu, instr, rs1: int, rs2: int, value: int | None, latency: int,
          into: dict[str, int]) -> None:
    """Add the events of NFU instruction ``instr`` (operands ``rs1``, ``rs2``, its result
    ``value`` and ``latency`` as the golden ``nfu`` returned them, executed just now) to
    ``into``. The range rules read only configuration registers, which the counted
    operations leave as they found them (but STATUS), so they are applied afterwards."""
    op, lanes = instr.extra["op"], nfu.lanes
    rs1, rs2 = rs1 & WORD_MASK, rs2 & WORD_MASK
    into["nfu_busy"] += latency
    steps = latency - OVERHEAD.get(op, latency)
    for memory in STEP_READS.get(op, ()):
        into[memory] += lanes * steps
    if op in SETUP_READS:
        into[SETUP_READS[op]] += lanes
    if op in ("tick", "clear"):
        n = nfu.span_count(rs1, rs2, MASK_BITS if op == "tick" else nfu.config.neurons)
        into["neuron_write"] += n
        into["pre_write"] += n
        if op == "tick":
            into["neuron_update"] += n
            into["spike"] += (value or 0).bit_count()
    elif op == "prop":
        _, _, pre, _, post, _ = nfu.layer_clip(rs1)
        spikes = (rs2 & ((1 << pre) - 1)).bit_count()
        if spikes and post:
            into["neuron_write"] += post
            into["sop"] += spikes * post
    elif op == "elig":
        _, _, pre, _, post, _ = nfu.layer_clip(rs1)
        into["synapse_write"] += pre * post
        into["elig_update"] += pre * post
    elif op == "reward":
        _, _, pre, _, post, _ = nfu.layer_clip(rs1 & 0xFF)
        if rs1 >> 8 < post:
            into["synapse_write"] += pre
            into["weight_update"] += pre
    elif op == "inject":
        into["neuron_write"] += rs1 < nfu.config.neurons
    elif op == "set_n":
        if rs1 < nfu.config.neurons:
            into["neuron_write"] += 1
            into["pre_write"] += NEURON_FIELDS.index(instr.extra["field"]) in (TR, SPK)
    elif op == "set_s":
        into["synapse_write"] += rs1 < nfu.config.synapses

