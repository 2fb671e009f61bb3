"""The NFU component: configuration registers, banked neuron/synapse memories, pipelined
datapaths, control.

Timing contract (docs/hardware.md): an operation accepted in cycle 0 (``valid & ready``)
raises ``result_valid`` for one cycle in cycle ``latency``, the value of the row's
latency formula in docs/isa.md; all its state updates are visible from cycle
``latency + 1``, when the unit is ready again. Cycle 1 (SETUP) resolves ranges and
does single-cycle work; multi-cycle operations then issue one step per cycle in RUN
(its reads), whose data arrive one cycle later and pass through the operation's
pipeline (``lanes``) to its write stage. Every output of the unit (``ready``,
``result_valid``, ``result``, ``result_tag``, ``result_write``) is a register or a
register compared with a constant, so no path from the unit reaches into the core
through logic.

``NFU.elaborate`` builds the logic with ``_Builder``, one method per job, each
returning a record of what later jobs read; the methods are Python, not submodules:
the module hierarchy (and so pysim's processes) stays flat.
"""

from dataclasses import dataclass
from typing import Any

from amaranth import Cat, Const, Module, Mux, Signal, Value, signed, unsigned
from amaranth.lib import data, enum, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In

from spikekal.hw.flat import flat
from spikekal.hw.nfu import lanes
from spikekal.hw.nfu.arith import below, rshr, saturate, saturate_fits
from spikekal.hw.nfu.banks import neuron_rows
from spikekal.hw.nfu.decode import Op, decode_into
from spikekal.hw.nfu.lanes import STAGES, WRITE_STAGE, Config, Registers, fit, pick, wire
from spikekal.hw.nfu.port import NFUPort
from spikekal.hw.nfu.rows import PackedRow
from spikekal.isa.table import NEURON_FIELDS, NEURON_SCHEMA, SYNAPSE_FIELDS, SYNAPSE_SCHEMA
from spikekal.nfu.config import BIAS, MASK_BITS, SPK, TR, E, I, NFUConfig, V, W
from spikekal.nfu.registers import (LAYER_BASE, LAYER_FIELDS, LAYER_STRIDE, STATUS_CFG,
                                    STATUS_LAYER, STATUS_RANGE, register_map)

# memories whose reads never need a value written in the same cycle: Yosys may leave a
# collision undefined (yosys_flows.COLLISION), which the block RAMs give without logic
NO_COLLISION = {"no_rw_check": 1}
# the stage whose final step raises result_valid (one cycle after the write stage's
# predecessor, whose flag is registered): latency = 1 + RESULT_STAGE + steps
RESULT_STAGE = {Op.TICK: WRITE_STAGE["tick"], Op.PROP: WRITE_STAGE["prop"],
                Op.ELIG: WRITE_STAGE["elig"], Op.REWARD: WRITE_STAGE["reward"],
                Op.GET_N: 2, Op.GET_S: 2, Op.CFGR: 1, Op.CLEAR: 1}
SINGLE = (Op.SET_N, Op.SET_S, Op.INJECT, Op.CFGW)   # done in SETUP: latency 1
DESCRIPTOR_BITS = 16                                # a layer descriptor field (DESC_MAX)


def descriptor_bounds(config: NFUConfig) -> dict:
    """Per layer descriptor field, the count it bounds a layer's range to: (the size its
    base lies in, or None for a count; the cap of the count). A field's bound is
    min(cap, size - field) (0 when the field is not below the size) or min(cap, field):
    the pre count is the least of PRE_COUNT's, PRE_BASE's and W_BASE's bounds, the post
    count the lesser of POST_COUNT's and POST_BASE's."""
    N = config.neurons
    return {"PRE_BASE": (N, MASK_BITS), "PRE_COUNT": (None, MASK_BITS),
            "POST_BASE": (N, config.syn_cols), "POST_COUNT": (None, config.syn_cols),
            "W_BASE": (config.syn_rows, MASK_BITS)}


class Phase(enum.Enum, shape=2):  # type: ignore[call-arg]  # an untyped base to mypy
    """Control state: waiting, resolving ranges (cycle 1), stepping through memory."""

    IDLE = 0
    SETUP = 1
    RUN = 2


def _log2(x: int) -> int:
    """log2 of a power of two."""
    return x.bit_length() - 1


def _or(values):
    """OR of a list of 1-bit values."""
    result = values[0]
    for value in values[1:]:
        result = result | value
    return result


def _field_shape(config, f):
    """Storage shape of a neuron or synapse field (``table.Field``) in ``config``."""
    bits = config.field_bits(f)
    return signed(bits) if f.signed else unsigned(bits)


def _reg_shape(reg):
    """Storage shape of a configuration register from its value range."""
    if reg.lo < 0:
        return signed(max((-reg.lo - 1).bit_length(), reg.hi.bit_length()) + 1)
    return unsigned(max(1, reg.hi.bit_length()))


class NFU(wiring.Component):
    """The neuromorphic functional unit for one ``NFUConfig`` (sizes, widths, LANES and the
    registers fixed at elaboration).

    Bank b keeps its neurons' fields in the rows of ``neuron_mem[b]`` (layout
    ``neuron_row``), a copy of their trace and spike fields in ``pre_mem[b]`` (read
    as presynaptic neurons, ``pre_row``) and its synapses' weight and eligibility in
    ``syn_mem[b]`` (``syn_row``); placement in ``spikekal.hw.nfu.banks``. The layer
    descriptors are the rows of ``layer_mem`` (per descriptor field its 16 bits and its
    bound, ``descriptor_bounds``), read whole when an operation is accepted; a field
    fixed at elaboration is a constant, and ``layer_mem`` holds only the fields some
    layer can write. Configuration register k is ``cfg[k]``: a field of the signal
    ``cfg_file``, a constant for a register fixed at elaboration, or a field of a
    ``layer_mem`` row.
    """

    port: In(NFUPort())

    def __init__(self, config: NFUConfig | None = None):
        self.config = c = config or NFUConfig()
        super().__init__()
        L = c.lanes
        self.registers = register_map(c)
        n_shapes = [_field_shape(c, f) for f in NEURON_SCHEMA]
        self.neuron_ranges = c.neuron_field_ranges()
        self.neuron_row = PackedRow(n_shapes)
        self.pre_row = PackedRow([n_shapes[TR], n_shapes[SPK]])
        self.syn_row = PackedRow([_field_shape(c, f) for f in SYNAPSE_SCHEMA])
        rows = neuron_rows(c.neurons, L)
        self.neuron_mem = [Memory(shape=self.neuron_row.width, depth=rows, init=[],
                                  attrs=NO_COLLISION) for _ in range(L)]
        self.pre_mem = [Memory(shape=self.pre_row.width, depth=rows, init=[],
                               attrs=NO_COLLISION) for _ in range(L)]
        self.syn_mem = [Memory(shape=self.syn_row.width, depth=c.synapses // L, init=[],
                               attrs=NO_COLLISION) for _ in range(L)]
        # each descriptor field is stored with its bound (``descriptor_bounds``), made when the
        # field is written, so that SETUP's range clipping starts from the bounds; a row's
        # reset value is the all-zero descriptor's. A field fixed at elaboration in a layer
        # (NFUConfig.fixed) is a constant there, and the rows hold only the fields some
        # layer can write (none: no memory)
        self.bounds = descriptor_bounds(c)
        self.bound_bits = max(cap for _, cap in self.bounds.values()).bit_length()
        self.descriptor_bits = DESCRIPTOR_BITS + self.bound_bits
        self.fixed_descriptors = {
            name: [self.registers[LAYER_BASE + LAYER_STRIDE * layer + k].reset
                   if self.registers[LAYER_BASE + LAYER_STRIDE * layer + k].fixed else None
                   for layer in range(c.layers)]
            for k, name in enumerate(LAYER_FIELDS)}
        self.stored_fields = tuple(name for name in LAYER_FIELDS
                                   if None in self.fixed_descriptors[name])
        self.any_fixed_descriptor = any(v is not None for per_layer in
                                        self.fixed_descriptors.values() for v in per_layer)
        zero_row = 0
        for k, name in enumerate(self.stored_fields):
            zero_row |= self.bound_of(name, 0) << (self.descriptor_bits * k + DESCRIPTOR_BITS)
        self.layer_mem = None if not self.stored_fields else Memory(
            shape=self.descriptor_bits * len(self.stored_fields), depth=c.layers,
            init=[zero_row] * c.layers, attrs=NO_COLLISION)
        # the writable scalar registers as fields of one signal: pysim then updates one value
        # per clock edge rather than one per register (the NFU is idle most cycles in a SoC)
        writable = {index: reg for index, reg in self.registers.items()
                    if reg.kind != "ro" and not reg.fixed and index < LAYER_BASE}
        layout = data.StructLayout({reg.name: _reg_shape(reg) for reg in writable.values()})
        self.cfg_file = Signal(layout, init={reg.name: reg.reset for reg in writable.values()},
                               name="cfg")
        self.cfg = {index: (self.cfg_file[reg.name] if index in writable
                            else Const(reg.reset, _reg_shape(reg)))
                    for index, reg in self.registers.items()
                    if reg.kind != "ro" and index < LAYER_BASE}
        rows = self.layer_mem.data if self.layer_mem is not None else []
        for layer in range(c.layers):
            for k, name in enumerate(LAYER_FIELDS):
                fixed = self.fixed_descriptors[name][layer]
                if fixed is not None:
                    value = Const(fixed, DESCRIPTOR_BITS)
                else:
                    start = self.descriptor_bits * self.stored_fields.index(name)
                    value = rows[layer][start:start + DESCRIPTOR_BITS]
                self.cfg[LAYER_BASE + LAYER_STRIDE * layer + k] = value

    def bound_of(self, name: str, value: int) -> int:
        """The bound of descriptor field ``name`` holding the constant ``value``
        (``descriptor_bounds``; ``_Builder.descriptor_bound`` makes it in gates)."""
        size, cap = self.bounds[name]
        if size is not None:
            value = size - value if value < size else 0
        return min(value, cap)

    def elaborate(self, platform):
        return _Builder(self).build()


# ---- the records the builder's jobs pass on -------------------------------------------------

@dataclass
class _Ports:
    """Per bank: the read ports of the neuron rows (A), the presynaptic copy (B) and the
    synapse rows, and one write port of each (an enable per bit, see ``PackedRow``)."""

    neuron_read: list
    pre_read: list
    synapse_read: list
    neuron_write: list
    pre_write: list
    synapse_write: list


@dataclass
class _Addresses:
    """The neuron row each bank addresses (port A, and the writes of SETUP and clear), the
    get/set synapse address (bank, address in the bank), and per bank the module of its
    addressing and write-port control."""

    base_bank: Value
    neuron: list
    synapse_bank: Value
    synapse_single: Value
    bank_modules: list


@dataclass
class _Descriptor:
    """The layer descriptor an operation names (field name -> value, and -> its bound,
    there in SETUP), per field whether it is fixed in that layer (a 1-bit value), and
    the descriptor memory's write port (a cfgw of a stored field; None without one)."""

    fields: dict
    bounds: dict
    fixed: dict
    write: Any                # a lib.memory WritePort


@dataclass
class _Saturated:
    """The operand of a write saturated to each field and register shape: SETUP's cfgw
    saturates rs1, every other write rs2, each read signed or unsigned as its shape, so
    the writes share one saturation per shape. shape -> (value, already in range)."""

    values: dict


@dataclass
class _Ranges:
    """What SETUP resolves from the latched operands (``_Builder.ranges``)."""

    neuron_ok: Value    # rs1 is a neuron
    synapse_ok: Value   # rs1 is a synapse
    span_n: Value       # neurons a tick or clear processes
    span_clipped: Value  # span_n is below rs2
    span_any: Value     # span_n is not 0
    layer_ok: Value     # the layer index exists
    pre: Value          # the layer's pre count, clipped
    post: Value         # its post count, clipped
    descriptor: dict    # the selected layer's descriptor fields, by LAYER_FIELDS name
    layer_range: Value  # the clipping changed a count
    reward_miss: Value  # a reward's post neuron lies outside the layer
    pre_eff: Value      # pre rows a reward updates (0 on a miss)
    spikes: Value       # the spike mask has bits inside the layer
    first_now: Value    # the index of the mask's lowest set bit (prop's first spike)
    rest_now: Value     # the mask's bits inside the layer above that one
    j_now: Value        # a reward's post neuron


@dataclass
class _Issue:
    """The step issued this cycle (``_Builder.issue``): its record for stage 1 (``info``,
    a ``StepInfo`` signal), whether it is issued and what it reads."""

    info: Signal
    issuing: Value       # a step is issued (its reads are enabled)
    last_issue: Value    # it is the operation's last step
    clear_write: Value   # nfu.clear writes its group now
    synapse_addr: list   # per bank, the synapse address read for the step
    pre_now: Value       # the pre neuron of an elig step


@dataclass
class _Data:
    """The memory data of the step in stage 1: field -> bank -> value."""

    neuron: list
    synapse: list
    pre: list


@dataclass
class _Lanes:
    """What the datapaths write: per bank, the tick's fields (stage 5), prop's current
    (stage 2), elig's eligibility (stage 4), reward's weight (stage 4); and the tick's
    spikes (stage 4)."""

    tick: list
    spikes: list
    prop: list
    elig: list
    reward: list


@dataclass
class _Writes:
    """The write strobes (one signal each, decided once for all banks) and the clamped
    values of the single-cycle writes."""

    set_n: Value
    inject: Value
    set_s: Value
    tick: Value          # stage 5 holds a tick step
    prop: Value          # stage 2 holds prop's last spike of a group
    elig: Value          # stage 4 holds an elig step
    reward: Value        # stage 4 holds a reward step
    field_hot: Value     # one bit per field: the operation's field
    neuron_set: list     # per neuron field, the value a set writes (the saturated operand)
    synapse_set: list    # per synapse field, the same
    inject_value: Value


def _step_info(c: NFUConfig, count_bits: int) -> data.StructLayout:
    """What a step carries from its issue to its write: whether it is a real step, the
    operation's last (``final``, also a marker for an operation of no steps), prop's
    first and last spike of a group, the group, the lanes inside the range, the bank
    rotations, and the addresses its writes go to."""
    L, lb = c.lanes, _log2(c.lanes)
    rows_n, rows_s = max(2, neuron_rows(c.neurons, L)), max(2, c.synapses // L)
    return data.StructLayout({
        "valid": 1, "final": 1, "first": 1, "last": 1, "group": count_bits, "active": L,
        "rot": max(1, lb), "pre_sel": max(1, lb),
        "neuron_row": data.ArrayLayout(range(rows_n), L),
        "synapse_addr": data.ArrayLayout(range(rows_s), L)})


class _Builder:
    """Builds the NFU's logic into ``m``, one job per method (see ``NFU.elaborate``).

    The latched state is struct signals, written through their views and read through
    ``flat`` ones (one slice per field): ``operation`` (the accepted instruction),
    ``step`` (the position of the running operation), ``span`` (the ranges SETUP
    resolved) and ``pipeline`` (the steps in stages 1 .. STAGES). Every job returns a
    record of what the later ones read.
    """

    def __init__(self, nfu: NFU):
        self.nfu = nfu
        self.c = c = nfu.config
        self.m = Module()
        self.port = nfu.port
        self.lanes, self.lane_bits = c.lanes, _log2(c.lanes)
        self.col_addr_bits = _log2(c.syn_cols // c.lanes)   # synapse-bank addresses per row
        self.count_bits = cb = max(c.neurons, c.syn_rows, MASK_BITS).bit_length() + 1
        self.phase = Signal(Phase, name="phase")
        self.in_setup = self.phase == Phase.SETUP
        self.in_run = self.phase == Phase.RUN
        self.busy = self.phase != Phase.IDLE
        # operand: the value a write saturates (rs1 for cfgw, else rs2), chosen at accept so
        # that no operation decode lies before the saturations
        self.operation = Signal(data.StructLayout({
            "op": Op, "field": 3, "rs1": 32, "rs2": 32, "operand": 32, "tag": 5, "imm": 12}),
            name="operation")
        # group: lane group (tick, clear, prop, elig) or row block (reward); pre_row: pre
        # row within a group (elig); more: a step remains to be issued; spike, rest: the
        # mask bit prop issues next (its index, found the cycle before) and the bits after it
        self.step = Signal(data.StructLayout({
            "group": cb, "pre_row": 6, "more": 1, "spike": 6, "rest": MASK_BITS}), name="step")
        # n counts neurons (tick, clear) or pre rows (elig, reward); get_bank/get_ok: where a
        # get's row is and whether it exists; reward: the saturated reward operand; first,
        # rest: the index of prop's first spike inside the layer and the mask bits after it
        # (where each group of post neurons starts)
        self.span = Signal(data.StructLayout({
            "n": cb, "post": cb, "groups": cb, "pre_base": 16, "post_base": 16, "w_base": 16,
            "j": 24, "first": 6, "rest": MASK_BITS, "get_bank": max(1, self.lane_bits), "get_ok": 1,
            "reward": signed(c.reward_bits)}), name="span")
        self.info_layout = _step_info(c, cb)
        self.pipeline = Signal(data.ArrayLayout(self.info_layout, STAGES), name="pipeline")
        self.o, self.s, self.r = flat(self.operation), flat(self.step), flat(self.span)
        pipe = flat(self.pipeline)
        self.stage = [None] + [pipe[k] for k in range(STAGES)]    # stage[k], k = 1..STAGES
        self.result = Signal(32, name="result")
        self.result_valid = Signal(name="result_valid")

    def build(self) -> Module:
        ports = self.memory_ports()
        dec_op, dec_field = self.decoder()
        cfg = self.configuration_values()
        saturated = self.saturations()
        descriptor = self.layer_descriptor(dec_op)
        ranges = self.ranges(descriptor)
        addresses = self.addresses()
        issue = self.issue(addresses)
        data_ = self.reads(ports, addresses, issue)
        lanes_ = self.datapaths(data_, addresses, cfg)
        writes = self.strobes(cfg, saturated, ranges)
        self.neuron_writes(ports, addresses, issue, lanes_, writes, cfg)
        self.synapse_writes(ports, addresses, lanes_, writes)
        cfg_value, flags = self.configuration_access(saturated, descriptor)
        self.setup(ranges, issue, flags, saturated)
        self.results(dec_op, data_, addresses, ranges, lanes_, cfg_value, issue)
        self.control(dec_op, dec_field, issue)
        return self.m

    # ---- helpers ----------------------------------------------------------------------
    def lane_of(self, b, rot):
        """Lane (offset within a group) held by bank b when lane 0 is in bank ``rot``."""
        L, lb = self.lanes, self.lane_bits
        return Const(b, max(1, lb)) if L == 1 else (b - rot)[:lb]

    def ceil_groups(self, x):
        """ceil(x / LANES)."""
        return (x + (self.lanes - 1)) >> self.lane_bits

    def is_op(self, *ops):
        """The latched operation is one of ``ops``."""
        return _or([self.o.op == op for op in ops])

    # ---- memory ports, decoder, configuration values --------------------------------------
    def memory_ports(self) -> _Ports:
        """A read and a write port on each bank's three memories."""
        nfu, m = self.nfu, self.m
        ports = _Ports([], [], [], [], [], [])
        for b in range(self.lanes):
            for name, mem, reads, writes in (
                    ("neurons", nfu.neuron_mem[b], ports.neuron_read, ports.neuron_write),
                    ("pre", nfu.pre_mem[b], ports.pre_read, ports.pre_write),
                    ("synapses", nfu.syn_mem[b], ports.synapse_read, ports.synapse_write)):
                m.submodules[f"{name}{b}"] = mem
                reads.append(mem.read_port())
                writes.append(mem.write_port(granularity=1))
        return ports

    def decoder(self):
        """The operation and field of the offered instruction; ready while idle."""
        m = self.m
        dec_op = Signal(Op, name="dec_op")
        dec_field = Signal(3, name="dec_field")
        m.submodules.decode = decoder = Module()
        decode_into(decoder, self.port.insn, dec_op, dec_field)
        m.d.comb += self.port.ready.eq(self.phase == Phase.IDLE)
        return dec_op, dec_field

    def configuration_values(self) -> Config:
        """The scalar registers by name (a Python int for one fixed at elaboration, so that
        its shifts are wiring) and the registered values derived from them."""
        nfu = self.nfu
        values = {}
        for index, reg in nfu.registers.items():
            if reg.kind != "ro" and index < LAYER_BASE:
                values[reg.name] = reg.reset if reg.fixed else nfu.cfg[index]
        cfg = Config(values)
        self.m.submodules.derived = dm = Module()
        cfg.derived = lanes.derived(self.m, self.c, Config({
            k: wire(dm, v, f"cfg_{k}") if not isinstance(v, int) else v
            for k, v in values.items()}), self.in_setup)
        return cfg

    # ---- ranges and addresses ------------------------------------------------------------
    def saturations(self) -> _Saturated:
        """One saturation of the write operand per shape of a field or writable register
        (every writable register spans the whole range of its shape), in module
        ``saturate``."""
        c, o = self.c, self.o
        self.m.submodules.saturate = sm = Module()
        shapes = [_field_shape(c, f) for f in (*NEURON_SCHEMA, *SYNAPSE_SCHEMA)]
        for reg in self.nfu.registers.values():
            if reg.kind == "rw" and not reg.fixed:
                shape = _reg_shape(reg)
                full = ((-(1 << (shape.width - 1)), (1 << (shape.width - 1)) - 1)
                        if shape.signed else (0, (1 << shape.width) - 1))
                assert (reg.lo, reg.hi) == full, f"{reg.name}: a saturation is its clamp"
                shapes.append(shape)
        operand = o.operand
        values = {}
        for k, shape in enumerate(dict.fromkeys(shapes)):
            value, fits = saturate_fits(operand.as_signed() if shape.signed else operand, shape)
            values[shape] = (wire(sm, value, f"saturated{k}"), wire(sm, fits, f"fits{k}"))
        return _Saturated(values)

    def layer_descriptor(self, dec_op) -> _Descriptor:
        """The descriptor of the layer an operation names, read from ``layer_mem`` when it
        is accepted (rs1's low bits; a cfgr/cfgw's layer from its index), there in SETUP:
        field name -> value. A field fixed in a layer is its constant, picked by the
        layer, which is registered beside the read."""
        c, port, m, nfu = self.c, self.port, self.m, self.nfu
        bits = max(0, (c.layers - 1).bit_length())
        imm_layer = (port.insn[20:32] - LAYER_BASE) >> _log2(LAYER_STRIDE)
        is_cfg = (dec_op == Op.CFGR) | (dec_op == Op.CFGW)
        address = Mux(is_cfg, imm_layer, port.rs1)[:bits]
        accept = port.valid & port.ready
        layer = Signal(max(1, bits), name="layer")
        if bits and nfu.any_fixed_descriptor:
            with m.If(accept):
                m.d.sync += layer.eq(address)
        chunks, layer_write = {}, None
        if nfu.layer_mem is not None:
            read = nfu.layer_mem.read_port()
            m.submodules.layers = nfu.layer_mem
            m.d.comb += [read.addr.eq(address), read.en.eq(accept)]
            width = nfu.descriptor_bits
            layer_write = nfu.layer_mem.write_port(granularity=width)
            chunks = {name: read.data[width * k:width * (k + 1)]
                      for k, name in enumerate(nfu.stored_fields)}
        fields, bounds, fixed = {}, {}, {}
        for name in LAYER_FIELDS:
            per_layer = nfu.fixed_descriptors[name]
            stored = chunks.get(name)
            value = None if stored is None else stored[:DESCRIPTOR_BITS]
            bound = None if stored is None else stored[DESCRIPTOR_BITS:]
            fields[name] = _by_layer(layer, [value if v is None else Const(v, DESCRIPTOR_BITS)
                                             for v in per_layer])
            bounds[name] = _by_layer(layer, [
                bound if v is None else Const(nfu.bound_of(name, v), nfu.bound_bits)
                for v in per_layer])
            fixed[name] = _by_layer(layer, [Const(v is not None, 1) for v in per_layer])
        return _Descriptor(fields, bounds, fixed, layer_write)

    def ranges(self, descriptor: _Descriptor) -> _Ranges:
        """Neuron ranges (tick: at most 32, clear: at most the memory) and the layer
        descriptor, in their own module: they change only when an operation is accepted.
        Counts are compared at their own widths: a 32-bit operand beyond a count's range
        saturates to the range first."""
        c, o, m = self.c, self.o, self.m
        N, cb = c.neurons, self.count_bits
        m.submodules.ranges = rm = Module()
        limit = Mux(o.op == Op.TICK, MASK_BITS, N)
        in_memory = wire(rm, below(o.rs1, N), "in_memory")
        synapse_ok = wire(rm, below(o.rs1, c.synapses), "synapse_ok")
        avail = fit(N - o.rs1[:cb - 1], unsigned(cb))    # used only when rs1 < N
        count = wire(rm, saturate(o.rs2, unsigned(cb)), "count")   # above any span: rs2
        span_n = wire(rm, Mux(in_memory, _min(_min(count, avail), limit), 0), "span_n")
        # whether span_n is below the count, and not 0, decided beside it (SETUP's flags and
        # its marker come from these, not from the minimum)
        span_clipped = wire(rm, Mux(in_memory, (avail < count) | (limit < count), count != 0),
                            "span_clipped")
        span_any = wire(rm, in_memory & (o.rs2 != 0), "span_any")   # avail, limit >= 1
        is_reward = o.op == Op.REWARD
        # the layer: rs1, or rs1[7:0] for a reward
        layer_ok = wire(rm, Mux(is_reward, below(o.rs1[:8], c.layers), below(o.rs1, c.layers)),
                        "layer_ok")
        d = {name: wire(rm, value, f"d_{name}") for name, value in descriptor.fields.items()}
        bound = {name: wire(rm, value, f"b_{name}") for name, value in descriptor.bounds.items()}
        pre_bound = _least([bound[name] for name in ("PRE_COUNT", "PRE_BASE", "W_BASE")])
        post_bound = _least([bound[name] for name in ("POST_COUNT", "POST_BASE")])
        pre = wire(rm, Mux(layer_ok, pre_bound, 0), "pre")
        post = wire(rm, Mux(layer_ok, post_bound, 0), "post")
        # a count was clipped: it is above its cap, or another bound is below it (the
        # least is never above the count's own bound)
        pre_cap, post_cap = MASK_BITS, c.syn_cols
        layer_range = wire(rm, layer_ok & (
            _less(Const(pre_cap), d["PRE_COUNT"]) | (pre_bound != bound["PRE_COUNT"])
            | _less(Const(post_cap), d["POST_COUNT"]) | (post_bound != bound["POST_COUNT"])),
            "layer_range")
        j_now = o.rs1[8:32]
        reward_miss = wire(rm, is_reward & layer_ok & ~_less(j_now, post), "reward_miss")
        pre_eff = wire(rm, Mux(reward_miss, 0, pre), "pre_eff")
        # the mask's bits below pre: a shifted constant, one small function per bit; some
        # are set when rs2's lowest set bit lies below pre. That bit and the rest of the
        # mask after it are found from rs2 alone, beside the descriptor's path
        below_pre = ~(Const((1 << MASK_BITS) - 1, MASK_BITS) << pre[:6])[:MASK_BITS]
        mask = o.rs2[:MASK_BITS]
        spikes = wire(rm, (mask & below_pre).any(), "spikes")
        first_now = wire(rm, _lowest_index(mask), "first_now")
        rest_now = wire(rm, _without_lowest(mask) & below_pre, "rest_now")
        return _Ranges(in_memory, synapse_ok, span_n, span_clipped, span_any, layer_ok, pre,
                       post, d, layer_range, reward_miss, pre_eff, spikes, first_now, rest_now,
                       j_now)

    def addresses(self) -> _Addresses:
        """The neuron row each bank addresses: the range base (rs1, or a layer's post base
        for prop/elig) plus the group; the get/set synapse address (row = index / C,
        col = index % C). Each bank's addressing is its own module ``bank<b>``."""
        c, o, r, L, lb = self.c, self.o, self.r, self.lanes, self.lane_bits
        base = Mux((o.op == Op.PROP) | (o.op == Op.ELIG), r.post_base, o.rs1)
        base_row = base >> lb
        base_bank = base[:lb] if L > 1 else Const(0, 1)
        banks, neuron = [], []
        for b in range(L):
            self.m.submodules[f"bank{b}"] = bank = Module()
            banks.append(bank)
            neuron.append(wire(bank, base_row + self.s.group + (Const(b, 4) < base_bank),
                               f"naddr{b}"))
        s_row = o.rs1 >> _log2(c.syn_cols)
        s_col = o.rs1[:_log2(c.syn_cols)]
        synapse_bank = (s_row + s_col)[:lb] if L > 1 else Const(0, 1)
        return _Addresses(base_bank, neuron, synapse_bank,
                          (s_row << self.col_addr_bits) + (s_col >> lb), banks)

    # ---- issue ----------------------------------------------------------------------------
    def issue(self, addresses: _Addresses) -> _Issue:
        """RUN with a step left: issue the step (its reads), advance the step state and make
        its record for stage 1 (``info``); the marker of an operation without steps is
        issued in SETUP (``setup``)."""
        o, s, r, m, c = self.o, self.s, self.r, self.m, self.c
        L, lb = self.lanes, self.lane_bits
        step = self.step
        info = Signal(self.info_layout, name="issue")
        issuing = self.in_run & s.more
        last_issue = Signal()
        syn_offset = Signal(6)               # the step's synapse row beyond w_base
        syn_row = r.w_base + syn_offset
        syn_rot = syn_row[:lb] if L > 1 else Const(0, 1)
        syn_addr = [Signal(range(max(2, c.synapses // L)), name=f"saddr{b}") for b in range(L)]
        group_base = s.group * L
        base_bank = addresses.base_bank
        active = Cat(*[(group_base + self.lane_of(b, base_bank)) < r.n for b in range(L)])
        post_active = Cat(*[(group_base + self.lane_of(b, base_bank)) < r.post
                            for b in range(L)])
        # prop's spike index is a register: the synapse address is w_base plus it, and the
        # search for the next one runs beside, into the register
        last_spike = s.rest == 0
        last_group = s.group + 1 >= r.groups
        pre_now = r.pre_base + s.pre_row
        # row * (columns / LANES) + group: the group is below columns / LANES while a step
        # issues, so the sum is the two side by side (no adder after syn_row's)
        column = Value.cast(s.group)[:self.col_addr_bits]
        row_addr = Cat(column, Const(0, self.col_addr_bits - len(column)), syn_row)
        m.d.comb += [syn_addr[b].eq(row_addr) for b in range(L)]
        m.d.comb += [info.valid.eq(issuing & (o.op != Op.CLEAR)), info.group.eq(s.group)]
        m.d.comb += [info.neuron_row[b].eq(addresses.neuron[b]) for b in range(L)]
        m.d.comb += [info.synapse_addr[b].eq(syn_addr[b]) for b in range(L)]
        with m.If(issuing):
            with m.Switch(o.op):
                with m.Case(Op.TICK, Op.CLEAR):
                    m.d.comb += [last_issue.eq(last_group), info.active.eq(active)]
                    m.d.sync += step.group.eq(s.group + 1)
                with m.Case(Op.PROP):
                    m.d.comb += [syn_offset.eq(s.spike),
                                 last_issue.eq(last_group & last_spike),
                                 info.first.eq(s.rest == r.rest),
                                 info.last.eq(last_spike), info.active.eq(post_active),
                                 info.rot.eq((syn_rot - base_bank)[:lb] if L > 1 else 0)]
                    with m.If(last_spike):
                        m.d.sync += [step.spike.eq(r.first), step.rest.eq(r.rest),
                                     step.group.eq(s.group + 1)]
                    with m.Else():
                        m.d.sync += [step.spike.eq(_lowest_index(s.rest)),
                                     step.rest.eq(_without_lowest(s.rest))]
                with m.Case(Op.ELIG):
                    last_row = s.pre_row + 1 >= r.n
                    m.d.comb += [syn_offset.eq(s.pre_row),
                                 last_issue.eq(last_group & last_row),
                                 info.rot.eq((base_bank - syn_rot)[:lb] if L > 1 else 0),
                                 info.pre_sel.eq(pre_now[:lb] if L > 1 else 0),
                                 info.active.eq(Cat(*[(group_base + self.lane_of(b, syn_rot))
                                                      < r.post for b in range(L)]))]
                    with m.If(last_row):
                        m.d.sync += [step.pre_row.eq(0), step.group.eq(s.group + 1)]
                    with m.Else():
                        m.d.sync += step.pre_row.eq(s.pre_row + 1)
                with m.Case(Op.REWARD):
                    # column j of LANES consecutive pre rows, one per bank
                    skew = (r.w_base + r.j)[:lb] if L > 1 else 0
                    acts = []
                    for b in range(L):
                        lane = self.lane_of(b, skew)
                        row_b = r.w_base + group_base + lane
                        m.d.comb += syn_addr[b].eq((row_b << self.col_addr_bits) + (r.j >> lb))
                        acts.append((group_base + lane) < r.n)
                    m.d.comb += [last_issue.eq(last_group), info.active.eq(Cat(*acts))]
                    m.d.sync += step.group.eq(s.group + 1)
            with m.If(last_issue):
                m.d.sync += step.more.eq(0)
        clear_write = issuing & (o.op == Op.CLEAR)
        return _Issue(info, issuing, last_issue, clear_write, syn_addr, pre_now)

    def reads(self, ports: _Ports, addresses: _Addresses, issue: _Issue) -> _Data:
        """Port A / port B / synapse read addresses, and reads enabled only where the data
        are used (a get in SETUP, a step that reads the memory): so no read meets a write
        to its address (``NO_COLLISION``), and an idle unit reads nothing."""
        o, L, lb, ports_ = self.o, self.lanes, self.lane_bits, ports
        neuron_en = _or([self.in_setup & (o.op == Op.GET_N),
                         issue.issuing & self.is_op(Op.TICK, Op.PROP, Op.ELIG)])
        pre_en = issue.issuing & (o.op == Op.ELIG)
        synapse_en = _or([self.in_setup & (o.op == Op.GET_S),
                          issue.issuing & self.is_op(Op.PROP, Op.ELIG, Op.REWARD)])
        m = self.m
        en = [wire(m, neuron_en, "neuron_en"), wire(m, pre_en, "pre_en"),
              wire(m, synapse_en, "synapse_en")]
        for b in range(L):
            addresses.bank_modules[b].d.comb += [
                ports_.neuron_read[b].addr.eq(addresses.neuron[b]),
                ports_.neuron_read[b].en.eq(en[0]),
                ports_.pre_read[b].addr.eq(issue.pre_now >> lb),
                ports_.pre_read[b].en.eq(en[1]),
                ports_.synapse_read[b].addr.eq(Mux(self.in_setup, addresses.synapse_single,
                                                   issue.synapse_addr[b])),
                ports_.synapse_read[b].en.eq(en[2])]
        nfu = self.nfu
        return _Data(
            list(zip(*[nfu.neuron_row.unpack(p.data) for p in ports_.neuron_read], strict=True)),
            list(zip(*[nfu.syn_row.unpack(p.data) for p in ports_.synapse_read], strict=True)),
            list(zip(*[nfu.pre_row.unpack(p.data) for p in ports_.pre_read], strict=True)))

    # ---- datapaths ------------------------------------------------------------------------
    def datapaths(self, d: _Data, addresses: _Addresses, cfg: Config) -> _Lanes:
        """Per lane, the tick, prop, elig and reward pipelines (``spikekal.hw.nfu.lanes``),
        each lane in its own modules ``tick<b>`` and ``syn<b>``."""
        c, m, L = self.c, self.m, self.lanes
        s1 = self.stage[1]
        out = _Lanes([], [], [], [], [])
        m.submodules.pre = pre_mod = Module()
        shared = Registers("elig_shared")
        tr_pre = wire(pre_mod, pick(d.pre[0], 0, s1.pre_sel, L), "tr_pre")
        spk_pre = wire(pre_mod, pick(d.pre[1], 0, s1.pre_sel, L), "spk_pre")
        elig_shared = lanes.elig_shared(shared, pre_mod, tr_pre, spk_pre, cfg)
        # each datapath's registers load only while its operation runs (pysim's work)
        shared.build(m, pre_mod, self.busy & (self.o.op == Op.ELIG))
        synapse_ops = self.busy & self.is_op(Op.ELIG, Op.REWARD)
        for b in range(L):
            m.submodules[f"tick{b}"] = tk = Module()
            m.submodules[f"syn{b}"] = sy = Module()
            regs = Registers(f"tick{b}")
            tick = lanes.tick_lane(regs, tk, [d.neuron[f][b] for f in range(len(NEURON_FIELDS))],
                                   b, cfg, c)
            regs.build(m, tk, self.busy & (self.o.op == Op.TICK))
            out.tick.append(tick.fields)
            out.spikes.append(tick.fired)
            acc = lanes.prop_accumulator(c, b)
            total, current = lanes.prop_lane(sy, acc, d.neuron[I][b],
                                             pick(d.synapse[W], b, s1.rot, L), s1.first, b, c)
            with m.If(s1.valid & (self.o.op == Op.PROP)):
                m.d.sync += acc.eq(total)
            out.prop.append(current)
            regs = Registers(f"elig{b}")
            out.elig.append(lanes.elig_lane(
                regs, sy, d.synapse[E][b], pick(d.neuron[TR], b, s1.rot, L),
                pick(d.neuron[SPK], b, s1.rot, L), elig_shared, b, cfg, c))
            out.reward.append(lanes.reward_lane(regs, sy, d.synapse[W][b], d.synapse[E][b],
                                                self.r.reward, b, cfg, c))
            regs.build(m, sy, synapse_ops)
        return out

    # ---- writes ---------------------------------------------------------------------------
    def strobes(self, cfg: Config, saturated: _Saturated, ranges: _Ranges) -> _Writes:
        """The write strobes, decided once for all banks (each bank only ANDs its own
        selects), and the saturated values of set and inject, in module ``strobes``."""
        c, o, m = self.c, self.o, self.m
        m.submodules.strobes = sm = Module()
        st = self.stage
        in_setup = self.in_setup
        # a set writes the operand saturated to its field's shape into that field's slot of
        # the row (no choice among shapes: the other fields' slots are not enabled); a
        # signal per field (without them Yosys 0.71's ABC9 fails an internal assertion on
        # the unit at LANES 2)
        neuron_set = [wire(sm, saturated.values[_field_shape(c, field)][0], f"set_n{k}")
                      for k, field in enumerate(NEURON_SCHEMA)]
        synapse_set = [wire(sm, saturated.values[_field_shape(c, field)][0], f"set_s{k}")
                       for k, field in enumerate(SYNAPSE_SCHEMA)]
        bias_shape = _field_shape(c, NEURON_SCHEMA[BIAS])
        if isinstance(cfg["IN_SHIFT"], int) and cfg["IN_SHIFT"] == 0:
            inject_value = neuron_set[BIAS]            # an inject is a set of the bias
        else:
            inject_value = wire(sm, saturate(rshr(o.rs2.as_signed(), cfg["IN_SHIFT"]),
                                             bias_shape), "inject_value")
        return _Writes(
            set_n=wire(sm, in_setup & (o.op == Op.SET_N) & ranges.neuron_ok, "w_set_n"),
            inject=wire(sm, in_setup & (o.op == Op.INJECT) & ranges.neuron_ok, "w_inject"),
            set_s=wire(sm, in_setup & (o.op == Op.SET_S) & ranges.synapse_ok, "w_set_s"),
            tick=wire(sm, st[WRITE_STAGE["tick"]].valid & (o.op == Op.TICK), "w_tick"),
            prop=wire(sm, st[WRITE_STAGE["prop"]].valid & st[WRITE_STAGE["prop"]].last
                      & (o.op == Op.PROP), "w_prop"),
            elig=wire(sm, st[WRITE_STAGE["elig"]].valid & (o.op == Op.ELIG), "w_elig"),
            reward=wire(sm, st[WRITE_STAGE["reward"]].valid & (o.op == Op.REWARD), "w_reward"),
            field_hot=wire(sm, Const(1, 1) << o.field, "field_hot"),
            neuron_set=neuron_set, synapse_set=synapse_set, inject_value=inject_value)

    def neuron_writes(self, ports: _Ports, addresses: _Addresses, issue: _Issue,
                      lanes_: _Lanes, w: _Writes, cfg: Config):
        """The neuron-row writes of set, inject, clear (at issue), tick (stage 5) and prop
        (stage 2), and the presynaptic copy of the trace and spike fields."""
        nfu, L = self.nfu, self.lanes
        sm = self.m.submodules.strobes
        here = wire(sm, Const(1, 1) << addresses.base_bank if L > 1 else Const(1, 1), "here_n")
        active = wire(sm, issue.info.active, "n_act")
        tick_stage, prop_stage = self.stage[WRITE_STAGE["tick"]], self.stage[WRITE_STAGE["prop"]]
        for b in range(L):
            bk = addresses.bank_modules[b]
            enables, values = [], []
            for f in range(len(NEURON_FIELDS)):
                # set and inject write in SETUP, clear, tick and prop while running: the
                # operand's saturation, the deepest value, passes one mux
                selects = [w.set_n & here[b] & w.field_hot[f]]
                written = w.neuron_set[f]
                if f == BIAS:
                    selects.append(w.inject & here[b])
                    if w.inject_value is not written:
                        written = Mux(w.inject, w.inject_value, written)
                    value = written
                else:
                    selects += [issue.clear_write & active[b], w.tick & tick_stage.active[b]]
                    running = cfg["V_REST"] if f == V else 0      # a clear's value
                    if f == I:
                        selects.append(w.prop & prop_stage.active[b])
                        running = Mux(w.prop, lanes_.prop[b], running)
                    running = Mux(w.tick, lanes_.tick[b][f], running)
                    value = Mux(self.in_setup, written, running)
                enables.append(_or(selects))
                values.append(value)
            addr = Mux(w.tick, tick_stage.neuron_row[b],
                       Mux(w.prop, prop_stage.neuron_row[b], addresses.neuron[b]))
            write, pre_write = ports.neuron_write[b], ports.pre_write[b]
            bk.d.comb += [write.en.eq(nfu.neuron_row.enable(bk, enables)), write.addr.eq(addr),
                          write.data.eq(nfu.neuron_row.pack(values)),
                          pre_write.en.eq(nfu.pre_row.enable(bk, [enables[TR], enables[SPK]])),
                          pre_write.addr.eq(addr),
                          pre_write.data.eq(nfu.pre_row.pack([values[TR], values[SPK]]))]

    def synapse_writes(self, ports: _Ports, addresses: _Addresses, lanes_: _Lanes,
                       w: _Writes):
        """The synapse-row writes of set (SETUP), elig and reward (stage 4)."""
        nfu, L = self.nfu, self.lanes
        sm = self.m.submodules.strobes
        here = wire(sm, Const(1, 1) << addresses.synapse_bank if L > 1 else Const(1, 1),
                    "here_s")
        single = wire(sm, addresses.synapse_single, "s_addr")
        elig_stage = self.stage[WRITE_STAGE["elig"]]
        reward_stage = self.stage[WRITE_STAGE["reward"]]
        for b in range(L):
            bk = addresses.bank_modules[b]
            set_here = w.set_s & here[b]
            w_en = (set_here & w.field_hot[W]) | (w.reward & reward_stage.active[b])
            e_en = (set_here & w.field_hot[E]) | (w.elig & elig_stage.active[b])
            write = ports.synapse_write[b]
            bk.d.comb += [
                write.en.eq(nfu.syn_row.enable(bk, [w_en, e_en])),
                write.addr.eq(Mux(w.reward, reward_stage.synapse_addr[b],
                                  Mux(w.elig, elig_stage.synapse_addr[b], single))),
                write.data.eq(nfu.syn_row.pack([Mux(w.reward, lanes_.reward[b], w.synapse_set[W]),
                                                Mux(w.elig, lanes_.elig[b], w.synapse_set[E])])),
            ]

    # ---- configuration access ---------------------------------------------------------
    def configuration_access(self, saturated: _Saturated, descriptor: _Descriptor):
        """nfu.cfgr / nfu.cfgw in SETUP: a write takes rs1 saturated to its register's shape
        (a fixed register only its value), a layer descriptor's field goes to
        ``layer_mem``. Returns what a cfgr reads and the STATUS flags' update (set_cfg,
        status_clear)."""
        c, nfu, o, m = self.c, self.nfu, self.o, self.m
        cfg_value = Signal(32, name="cfg_value")
        set_cfg = Signal(name="set_cfg")
        status_clear = Signal(3, name="status_clear")
        field = o.imm[:_log2(LAYER_STRIDE)]
        is_layer = ((o.imm >= LAYER_BASE) & (o.imm < LAYER_BASE + LAYER_STRIDE * c.layers)
                    & (field < len(LAYER_FIELDS)))
        value, fits = saturated.values[unsigned(DESCRIPTOR_BITS)]
        write = descriptor.write
        bits = max(0, (c.layers - 1).bit_length())
        if write is not None:
            # a bound from rs1 itself: the same as from its saturation (every size and cap
            # lies below the saturation's bound), without the operand's mux and saturation
            m.d.comb += [write.addr.eq(((o.imm - LAYER_BASE) >> _log2(LAYER_STRIDE))[:bits]),
                         write.data.eq(Cat(*[Cat(value, self.descriptor_bound(name, o.rs1))
                                             for name in nfu.stored_fields]))]
        with m.If(self.in_setup & ((o.op == Op.CFGR) | (o.op == Op.CFGW))):
            with m.If(is_layer):
                with m.Switch(field):
                    for k, name in enumerate(LAYER_FIELDS):
                        with m.Case(k):
                            m.d.comb += cfg_value.eq(descriptor.fields[name])
                with m.If(o.op == Op.CFGW):
                    self._descriptor_write(field, descriptor, fits, cfg_value, set_cfg)
            with m.Else():
                with m.Switch(o.imm):
                    for index, reg in nfu.registers.items():
                        if index < LAYER_BASE:
                            with m.Case(index):
                                self._register_access(index, reg, saturated, cfg_value,
                                                      set_cfg, status_clear)
                    with m.Default():
                        m.d.comb += set_cfg.eq(1)
        return cfg_value, (set_cfg, status_clear)

    def _descriptor_write(self, field, descriptor, fits, cfg_value, set_cfg):
        """A cfgw of descriptor field ``field`` (its index in ``LAYER_FIELDS``) in SETUP: into
        its chunk of ``layer_mem`` (CFG if rs1 saturated), or, where the layer has the field
        fixed, CFG unless rs1 is its value."""
        o, m, nfu = self.o, self.m, self.nfu
        if not nfu.any_fixed_descriptor:
            # every field stored in every layer: the row's chunk k is field k
            m.d.comb += [descriptor.write.en.eq(Const(1, 1) << field), set_cfg.eq(~fits)]
            return
        is_field = {name: field == k for k, name in enumerate(LAYER_FIELDS)}
        fixed_here = _or([is_field[name] & descriptor.fixed[name] for name in LAYER_FIELDS])
        m.d.comb += set_cfg.eq(Mux(fixed_here, o.rs1 != cfg_value, ~fits))
        if descriptor.write is not None:
            m.d.comb += descriptor.write.en.eq(Cat(*[is_field[name] & ~descriptor.fixed[name]
                                                     for name in nfu.stored_fields]))

    def descriptor_bound(self, name: str, value):
        """The bound of descriptor field ``name`` holding ``value`` (``descriptor_bounds``),
        ``bound_bits`` wide."""
        size, cap = self.nfu.bounds[name]
        if size is not None:
            value = _room(value, size, self.count_bits)
        bound = Value.cast(_capped(value, cap))
        return Cat(bound, Const(0, self.nfu.bound_bits - len(bound)))

    def _register_access(self, index, reg, saturated, cfg_value, set_cfg, status_clear):
        """One scalar register's case of ``configuration_access``."""
        o, m, nfu = self.o, self.m, self.nfu
        write = o.op == Op.CFGW
        if reg.kind == "ro":
            m.d.comb += [cfg_value.eq(reg.reset), set_cfg.eq(write)]
            return
        sig = nfu.cfg[index]
        m.d.comb += cfg_value.eq(sig)
        if reg.kind == "w1c":
            with m.If(write):
                m.d.comb += status_clear.eq(o.rs1[:3])
        elif reg.fixed:
            # another value than the one cfg_value reads (the register's, sign-extended)
            m.d.comb += set_cfg.eq(write & (o.rs1 != cfg_value))
        else:
            value, fits = saturated.values[_reg_shape(reg)]
            with m.If(write):
                m.d.sync += sig.eq(value)
                m.d.comb += set_cfg.eq(~fits)

    # ---- setup ----------------------------------------------------------------------------
    def reward_operand(self, saturated: _Saturated):
        """A reward's R: rs2 saturated to reward_bits (the writes' saturation when a field
        or register has that shape)."""
        shape = signed(self.c.reward_bits)
        if shape in saturated.values:
            return saturated.values[shape][0]
        return saturate(self.o.rs2.as_signed(), shape)

    def setup(self, ranges: _Ranges, issue: _Issue, flags, saturated: _Saturated):
        """SETUP: latch the resolved ranges and the first step, raise the STATUS flags, and
        issue the marker of an operation that has no step (it flows to the result stage)."""
        o, m = self.o, self.m
        step, span, rg = self.step, self.span, ranges
        d = rg.descriptor
        set_cfg, status_clear = flags
        set_range, set_layer, more = Signal(), Signal(), Signal()
        marker = Signal(name="marker")
        with m.If(self.in_setup):
            with m.Switch(o.op):
                with m.Case(Op.TICK, Op.CLEAR):
                    m.d.comb += [set_range.eq(rg.span_clipped), more.eq(rg.span_any)]
                    m.d.sync += [span.n.eq(rg.span_n), span.groups.eq(self.ceil_groups(rg.span_n))]
                with m.Case(Op.PROP, Op.ELIG, Op.REWARD):
                    m.d.comb += [set_layer.eq(~rg.layer_ok),
                                 set_range.eq(rg.layer_range | rg.reward_miss)]
                    m.d.sync += [span.n.eq(rg.pre_eff), span.post.eq(rg.post),
                                 span.pre_base.eq(d["PRE_BASE"]),
                                 span.post_base.eq(d["POST_BASE"]), span.w_base.eq(d["W_BASE"]),
                                 span.j.eq(rg.j_now), span.first.eq(rg.first_now),
                                 span.rest.eq(rg.rest_now), step.spike.eq(rg.first_now),
                                 step.rest.eq(rg.rest_now),
                                 span.reward.eq(self.reward_operand(saturated))]
                    with m.Switch(o.op):
                        with m.Case(Op.PROP):
                            m.d.sync += span.groups.eq(self.ceil_groups(rg.post))
                            m.d.comb += more.eq(rg.spikes & (rg.post != 0))
                        with m.Case(Op.ELIG):
                            m.d.sync += span.groups.eq(self.ceil_groups(rg.post))
                            m.d.comb += more.eq((rg.pre != 0) & (rg.post != 0))
                        with m.Case(Op.REWARD):
                            m.d.sync += span.groups.eq(self.ceil_groups(rg.pre_eff))
                            m.d.comb += more.eq(rg.pre_eff != 0)
                with m.Case(Op.GET_N, Op.SET_N, Op.INJECT):
                    m.d.comb += set_range.eq(~rg.neuron_ok)
                with m.Case(Op.GET_S, Op.SET_S):
                    m.d.comb += set_range.eq(~rg.synapse_ok)
            m.d.sync += step.more.eq(more)
            m.d.comb += marker.eq(~more & ~self.is_op(*SINGLE))
        m.d.comb += issue.info.final.eq(marker | (issue.issuing & issue.last_issue))
        status = self.nfu.cfg[0]
        new = (Mux(set_range, STATUS_RANGE, 0) | Mux(set_cfg, STATUS_CFG, 0)
               | Mux(set_layer, STATUS_LAYER, 0))
        with m.If(self.in_setup):
            m.d.sync += status.eq((status & ~status_clear) | new)

    # ---- results and control --------------------------------------------------------------
    def results(self, dec_op, d: _Data, addresses: _Addresses, ranges: _Ranges, lanes_: _Lanes,
                cfg_value, issue: _Issue):
        """The result register (tick: the spike mask, gathered in stage 4; get: the field read,
        in stage 1; cfgr: the register, in SETUP) and result_valid, registered from the
        operation's flag one stage before its result stage."""
        m, o, r, port = self.m, self.o, self.r, self.port
        L, span = self.lanes, self.span
        accept = port.valid & port.ready
        with m.If(self.in_setup):
            m.d.sync += [span.get_bank.eq(Mux(o.op == Op.GET_S, addresses.synapse_bank,
                                              addresses.base_bank)),
                         span.get_ok.eq(Mux(o.op == Op.GET_S, ranges.synapse_ok,
                                            ranges.neuron_ok))]
        get = Signal(32, name="get")
        with m.Switch(o.field):
            for f in range(len(NEURON_FIELDS)):
                with m.Case(f):
                    with m.If(o.op == Op.GET_N):
                        m.d.comb += get.eq(pick(d.neuron[f], 0, r.get_bank, L))
                    if f < len(SYNAPSE_FIELDS):
                        with m.If(o.op == Op.GET_S):
                            m.d.comb += get.eq(pick(d.synapse[f], 0, r.get_bank, L))
        spike_stage = self.stage[WRITE_STAGE["tick"] - 1]
        new_bits = 0
        for b in range(L):
            lane = self.lane_of(b, addresses.base_bank)
            position = (spike_stage.group * L + lane)[:5]
            new_bits = new_bits | ((lanes_.spikes[b] & spike_stage.active[b]) << position)
        s1 = self.stage[1]
        # the cases exclude each other (a get's stage 1 is never IDLE, SETUP or a tick's);
        # the get, whose data come from a memory read, passes the last mux only
        with m.If(s1.final & self.is_op(Op.GET_N, Op.GET_S)):
            m.d.sync += self.result.eq(Mux(r.get_ok, get, 0))
        with m.Elif(accept):
            m.d.sync += self.result.eq(0)
        with m.Elif(self.in_setup & (o.op == Op.CFGR)):
            m.d.sync += self.result.eq(cfg_value)
        with m.Elif(spike_stage.valid & (o.op == Op.TICK)):
            m.d.sync += self.result.eq(self.result | new_bits)
        final_in = [issue.info.final] + [self.stage[k].final for k in range(1, STAGES + 1)]
        done_next = Signal(name="done_next")
        with m.Switch(o.op):
            for op, stage in RESULT_STAGE.items():
                with m.Case(op):
                    m.d.comb += done_next.eq(self.busy & final_in[stage - 1])
        single = _or([dec_op == op for op in SINGLE])
        m.d.sync += self.result_valid.eq(done_next | (accept & single))
        m.d.comb += [
            port.result.eq(self.result),
            port.result_valid.eq(self.result_valid),
            port.result_tag.eq(o.tag),
            port.result_write.eq(self.is_op(Op.TICK, Op.GET_N, Op.GET_S, Op.CFGR)),
        ]

    def control(self, dec_op, dec_field, issue: _Issue):
        """IDLE -> SETUP on an offered instruction (latching it, emptying the pipeline),
        SETUP -> IDLE (single-cycle operations) or RUN, RUN -> IDLE with the result; the
        pipeline advances while the unit is busy."""
        m, port, phase, operation, step = self.m, self.port, self.phase, self.operation, self.step
        issue_info = Value.cast(issue.info)
        with m.Switch(phase):
            with m.Case(Phase.IDLE):
                with m.If(port.valid):
                    m.d.sync += [phase.eq(Phase.SETUP), operation.op.eq(dec_op),
                                 operation.field.eq(dec_field), operation.rs1.eq(port.rs1),
                                 operation.rs2.eq(port.rs2),
                                 operation.operand.eq(Mux(dec_op == Op.CFGW, port.rs1, port.rs2)),
                                 operation.tag.eq(port.tag),
                                 operation.imm.eq(port.insn[20:32]), step.group.eq(0),
                                 step.pre_row.eq(0), self.pipeline.eq(0)]
            with m.Case(Phase.SETUP):
                m.d.sync += phase.eq(Mux(self.is_op(*SINGLE), Phase.IDLE, Phase.RUN))
            with m.Case(Phase.RUN):
                with m.If(self.result_valid):
                    m.d.sync += phase.eq(Phase.IDLE)
        with m.If(self.busy):
            m.d.sync += self.pipeline.eq(Cat(issue_info, Value.cast(self.pipeline)[
                :len(issue_info) * (STAGES - 1)]))


def _lowest_index(mask):
    """The index of ``mask``'s lowest set bit (0 when none is): the bit isolated by one carry
    chain (x & -x), its index an OR per bit, not a priority chain of muxes."""
    lowest = mask & (~mask + 1)[:len(mask)]
    return Cat(*[_or([lowest[k] for k in range(len(mask)) if k >> j & 1])
                 for j in range((len(mask) - 1).bit_length())])


def _without_lowest(mask):
    """``mask`` with its lowest set bit cleared."""
    return mask & (mask - 1)[:len(mask)]


def _min(a, b):
    """min(a, b) of two unsigned values."""
    return Mux(a < b, a, b)


def _by_layer(layer, values):
    """values[layer] (one per layer): the value itself when every layer has the same one
    (a stored field's memory chunk, or one constant)."""
    if all(v is values[0] or (isinstance(v, Const) and isinstance(values[0], Const)
                              and v.value == values[0].value and len(v) == len(values[0]))
           for v in values):
        return values[0]
    result = values[-1]
    for k in reversed(range(len(values) - 1)):
        result = Mux(layer == k, values[k], result)
    return result


def _capped(value, cap: int):
    """min(value, cap) for an unsigned value and a power of two ``cap``: a test of the bits
    at and above the cap's, log2(cap) + 1 bits wide."""
    value, width = Value.cast(value), cap.bit_length() - 1
    if len(value) <= width:
        return value
    return Mux(value[width:].any(), cap, value[:width])


def _least(values):
    """The least of unsigned values (signals or constants), all compared at once: the
    first value that is below every earlier one and no greater than every later one."""
    result = 0
    for i, v in enumerate(values):
        if isinstance(v, int) and any(isinstance(u, int) and u < v for u in values):
            continue                      # a smaller constant: never the least
        picks = [Value.cast(v < u) for u in values[:i]] + [Value.cast(v <= u)
                                                           for u in values[i + 1:]]
        result = result | Mux(_and(picks), v, 0)
    return result


def _and(values):
    """AND of 1-bit values (true for none)."""
    result = Const(1, 1)
    for value in values:
        result = result & value
    return result


def _less(small, wide):
    """small < wide for an unsigned ``small`` narrower than ``wide``: wide's bits above
    small's, or a compare at small's width."""
    small, wide = Value.cast(small), Value.cast(wide)
    if len(wide) <= len(small):
        return small < wide
    return wide[len(small):].any() | (small < wide[:len(small)])


def _room(base, size: int, bits: int):
    """size - base when base < size (unsigned ``base``), else 0: ``bits`` wide."""
    return Mux(below(base, size), fit(size - base[:bits - 1], unsigned(bits)), 0)
