"""The NFU configuration register map: index, name, value range and reset value.

Registers are read by ``nfu.cfgr`` and written by ``nfu.cfgw`` (index in the
immediate). The ranges depend on the ``NFUConfig`` widths, so the map is built
per configuration; the golden model, the docs and the gateware use this map.
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.nfu.config import NFUConfig

# STATUS bits (sticky; a cfgw of STATUS clears the bits written as 1).
STATUS_RANGE = 1 << 0   # neuron/synapse index or a count beyond memory, layer, mask or column
STATUS_CFG = 1 << 1     # bad config index, read-only write, or a clamped config value
STATUS_LAYER = 1 << 2   # layer index >= layers
STATUS_BITS = STATUS_RANGE | STATUS_CFG | STATUS_LAYER

LAYER_BASE = 32          # descriptor of layer l starts at LAYER_BASE + LAYER_STRIDE * l
LAYER_STRIDE = 8
LAYER_FIELDS = ("PRE_BASE", "PRE_COUNT", "POST_BASE", "POST_COUNT", "W_BASE")

DECAY_SHIFT_MAX = 15     # decay shifts are 4 bits
SHIFT_MAX = 31           # the other shifts are 5 bits
DESC_MAX = 0xFFFF        # layer descriptor fields are 16 bits


@dataclass(frozen=True)
class Register:
    """One configuration register: ``kind`` is 'rw', 'ro' (sizes) or 'w1c' (STATUS)."""

    index: int
    name: str
    lo: int
    hi: int
    reset: int
    kind: str
    text: str
    fixed: bool = False    # set at elaboration: lo = hi = reset (NFUConfig.fixed)

    @property
    def signed(self) -> bool:
        return self.lo < 0


# name, index, range selector, reset selector, text
_SCALARS = (
    ("STATUS", 0, "status", "zero", "sticky error flags: bit 0 RANGE, bit 1 CFG, bit 2 LAYER"),
    ("NEURONS", 1, "ro", "neurons", "neurons in neuron memory (read-only)"),
    ("SYN_ROWS", 2, "ro", "syn_rows", "synapse memory rows (read-only)"),
    ("SYN_COLS", 3, "ro", "syn_cols", "synapse memory columns (read-only)"),
    ("LAYERS", 4, "ro", "layers", "layer descriptors (read-only)"),
    ("K_V", 8, "decay", "zero", "membrane decay shift: V - V_REST leaks by 2^-K_V per tick"),
    ("K_I", 9, "decay", "zero", "synaptic current decay shift"),
    ("K_IV", 10, "decay", "zero", "current-to-membrane shift: V gains (I + bias) >> K_IV"),
    ("K_TR", 11, "decay", "zero", "STDP trace decay shift"),
    ("K_DEC", 12, "decay", "zero", "decoder trace decay shift"),
    ("K_E", 13, "decay", "zero", "eligibility decay shift"),
    ("V_TH", 16, "v", "vmax", "firing threshold: spike when V >= V_TH"),
    ("V_RESET", 17, "v", "zero", "membrane value after a spike"),
    ("V_REST", 18, "v", "zero", "resting potential V leaks towards"),
    ("IN_SHIFT", 19, "shift", "zero", "input scaling: nfu.inject stores rs2 >> IN_SHIFT"),
    ("A_TR", 20, "trace", "zero", "STDP trace increment per spike"),
    ("A_DEC", 21, "dec", "zero", "decoder trace increment per spike"),
    ("A_PLUS", 22, "amp", "zero", "potentiation amplitude (times the pre trace)"),
    ("A_MINUS", 23, "amp", "zero", "depression amplitude (times the post trace)"),
    ("E_SHIFT", 24, "shift", "zero", "STDP term shift: (A * trace) >> E_SHIFT"),
    ("LR_SHIFT", 25, "shift", "zero", "learning-rate shift: w += (R * e) >> LR_SHIFT"),
    ("W_MIN", 26, "w", "wmin", "lower weight bound of nfu.reward"),
    ("W_MAX", 27, "w", "wmax", "upper weight bound of nfu.reward"),
    ("RESET_MODE", 28, "mode", "zero",
     "spike reset: 0 V = V_RESET; 1 V = sat_v(V - (V_TH - V_RESET)) (subtraction)"),
)
SCALAR_NAMES = tuple(name for name, *_ in _SCALARS)  # the registers every NFU has, in order


def register_map(config: NFUConfig) -> dict[int, Register]:
    """Every configuration register of an NFU with this configuration, by index."""
    s, u = config.signed_range, config.unsigned_range
    vmin, vmax = s(config.v_bits)
    wmin, wmax = s(config.w_bits)
    ranges = {
        "status": (0, STATUS_BITS), "ro": (0, 0xFFFF), "decay": (0, DECAY_SHIFT_MAX),
        "shift": (0, SHIFT_MAX), "v": (vmin, vmax), "trace": u(config.trace_bits),
        "dec": u(config.dec_bits), "amp": u(config.amp_bits), "w": (wmin, wmax),
        "mode": (0, 1),
    }
    resets = {"zero": 0, "vmax": vmax, "wmin": wmin, "wmax": wmax,
              "neurons": config.neurons, "syn_rows": config.syn_rows,
              "syn_cols": config.syn_cols, "layers": config.layers}
    regs = {}
    for name, index, rng, reset, text in _SCALARS:
        kind = {"status": "w1c", "ro": "ro"}.get(rng, "rw")
        value = config.fixed_value(name)
        if value is None:
            regs[index] = Register(index, name, *ranges[rng], resets[reset], kind, text)
        else:
            regs[index] = Register(index, name, value, value, value, kind, text, fixed=True)
    for layer in range(config.layers):
        for k, field in enumerate(LAYER_FIELDS):
            index = LAYER_BASE + LAYER_STRIDE * layer + k
            name, text = f"L{layer}_{field}", \
                f"layer {layer} descriptor: {field.lower().replace('_', ' ')}"
            value = config.fixed_value(name)
            if value is None:
                regs[index] = Register(index, name, 0, DESC_MAX, 0, "rw", text)
            else:
                regs[index] = Register(index, name, value, value, value, "rw", text, fixed=True)
    return regs


def index_of(name: str) -> int:
    """Index of a scalar register by name ('V_TH'), or of a layer field ('L1_W_BASE')."""
    for reg_name, index, *_ in _SCALARS:
        if reg_name == name:
            return index
    if name.startswith("L") and "_" in name:
        layer, field = name[1:].split("_", 1)
        if layer.isascii() and layer.isdigit() and field in LAYER_FIELDS:
            return LAYER_BASE + LAYER_STRIDE * int(layer) + LAYER_FIELDS.index(field)
    raise KeyError(name)
