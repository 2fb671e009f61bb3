"""The software NFU's state read back from the machine's RAM as the golden ``NFUState``."""
from __future__ import annotations

from spikekal.isa.table import NEURON_SCHEMA, SYNAPSE_SCHEMA
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import (register_map)

from spikekal.nfu.software.abi import PREFIX, cfg_words


# ---- reading the state back -----------------------------------------------------------
def read_state(config: NFUConfig, address_of, read_words):
    """The soft NFU's state as a golden ``NFUState``: ``address_of(symbol)`` gives a
    symbol's address, ``read_words(address, count)`` that many 32-bit words (unsigned)."""
    import numpy as np

    from spikekal.nfu.semantics import NFUState

    def values(name, count, signed):
        words = read_words(address_of(PREFIX + name), count)
        return [w - (1 << 32) if signed and w >> 31 else w for w in words]

    c = config
    neurons = np.array([values(f.name, c.neurons, f.signed) for f in NEURON_SCHEMA],
                       dtype=np.int64)
    synapses = np.array([values(f.name, c.synapses, f.signed) for f in SYNAPSE_SCHEMA],
                        dtype=np.int64).reshape(len(SYNAPSE_SCHEMA), c.syn_rows, c.syn_cols)
    regs = register_map(c)
    words = values("cfg", cfg_words(c), False)
    cfg = [w - (1 << 32) if i in regs and regs[i].signed and w >> 31 else w
           for i, w in enumerate(words)]
    return NFUState(neurons, synapses, cfg)
