"""The NFU component: configuration registers, banked neuron/synapse memories, datapath, control.

Timing contract (docs/hardware.md): an operation accepted in cycle 0 (``valid & ready``)
raises ``result_valid`` for one cycle in cycle ``latency``, the value of the row's
latency formula in docs/isa.md; all its state updates are visible from cycle
``latency + 1``, when the unit is ready again. Cycle 1 (SETUP) resolves ranges and
does single-cycle work; multi-cycle operations then run one step per cycle in RUN,
reading memories in the step's cycle and computing/writing in the next.

``NFU.elaborate`` calls one builder per job (``_Builder``: memory ports, ranges,
setup, configuration access, issue, read addresses, lane tick, neuron writes,
synapse writes, results, control). The builders are Python methods, not submodules:
the module hierarchy, and so pysim's processes, stay as they were in one method.
"""
from dataclasses import dataclass

from amaranth import Array, Cat, Const, Module, Mux, Signal, Value, signed, unsigned
from amaranth.lib import data, enum, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In

from spikekal.hw.nfu.port import NFUPort
from spikekal.hw.flat import flat
from spikekal.hw.nfu.arith import leak, min_max, rshr
from spikekal.hw.nfu.banks import neuron_rows
from spikekal.hw.nfu.decode import Op, decode_into
from spikekal.hw.nfu.rows import PackedRow
from spikekal.isa.table import NEURON_FIELDS, NEURON_SCHEMA, SYNAPSE_FIELDS, SYNAPSE_SCHEMA
from spikekal.nfu.config import (BIAS, CNT, DEC, MASK_BITS, SPK, TR, E, I, NFUConfig, V,
                                 W)
from spikekal.nfu.registers import (LAYER_BASE, LAYER_FIELDS, LAYER_STRIDE, STATUS_CFG,
                                    STATUS_LAYER, STATUS_RANGE, register_map)


class Phase(enum.Enum, shape=2):  # type: ignore[call-arg]  # an untyped base to mypy
    """Control state: waiting, resolving ranges (cycle 1), stepping through memory."""

    IDLE = 0
    SETUP = 1
    RUN = 2


def _log2(x: int) -> int:
    """log2 of a power of two."""
    return x.bit_length() - 1


def _wire(module, expr, name):
    """A signal driven (comb, in ``module``) by ``expr``: the lane datapaths live in their own
    small modules so that pysim re-evaluates each only when its own inputs change."""
    sig = Signal(Value.cast(expr).shape(), name=name)
    module.d.comb += sig.eq(expr)
    return sig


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
    """The neuromorphic functional unit for one ``NFUConfig`` (sizes, widths and LANES).

    Bank b keeps its neurons' fields in the rows of ``neuron_mem[b]`` (layout
    ``neuron_row``), a copy of their trace and spike fields in ``pre_mem[b]`` (read
    as presynaptic neurons, ``pre_row``) and its synapses' weight and eligibility in
    ``syn_mem[b]`` (``syn_row``); placement in ``spikekal.hw.nfu.banks``.
    Configuration register k is ``cfg[k]``, a field of the signal ``cfg_file``.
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
        self.neuron_mem = [Memory(shape=self.neuron_row.width, depth=rows, init=[])
                           for _ in range(L)]
        self.pre_mem = [Memory(shape=self.pre_row.width, depth=rows, init=[]) for _ in range(L)]
        self.syn_mem = [Memory(shape=self.syn_row.width, depth=c.synapses // L, init=[])
                        for _ in range(L)]
        # the writable registers as fields of one signal: pysim then updates one value per
        # clock edge rather than one per register (the NFU is idle most cycles in a SoC)
        writable = {index: reg for index, reg in self.registers.items() if reg.kind != "ro"}
        layout = data.StructLayout({reg.name: _reg_shape(reg) for reg in writable.values()})
        self.cfg_file = Signal(layout, init={reg.name: reg.reset for reg in writable.values()},
                               name="cfg")
        self.cfg = {index: self.cfg_file[reg.name] for index, reg in writable.items()}

    def elaborate(self, platform):
        b = _Builder(self)
        b.memory_ports()
        b.decoder()
        b.base_addresses()
        ranges = b.ranges()
        b.setup(ranges)
        b.configuration_access()
        issue = b.issue()
        b.read_addresses(issue)
        tick = b.lane_tick()
        b.neuron_writes(tick, issue)
        b.synapse_writes()
        b.results(ranges, tick, issue)
        b.control()
        return b.m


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
class _Ranges:
    """What SETUP resolves from the latched operands (``_Builder.ranges``)."""

    span_n: Value       # neurons a tick or clear processes
    layer_ok: Value     # the layer index exists
    pre: Value          # the layer's pre count, clipped
    post: Value         # its post count, clipped
    descriptor: dict    # the selected layer's descriptor fields, by LAYER_FIELDS name
    layer_range: Value  # the clipping changed a count
    reward_miss: Value  # a reward's post neuron lies outside the layer
    pre_eff: Value      # pre rows a reward updates (0 on a miss)
    bits_now: Value     # the spike mask inside the layer
    j_now: Value        # a reward's post neuron


@dataclass
class _Issue:
    """The step issued this cycle (``_Builder.issue``)."""

    last_issue: Signal   # the operation's last step is issued
    clear_write: Signal  # nfu.clear writes its group now
    active: Value        # lanes of the group inside the neuron range (tick, clear)
    synapse_addr: list   # per bank, the synapse address read for the step


@dataclass
class _Tick:
    """The lane datapaths' outputs for the step whose data arrived (``_Builder.lane_tick``)."""

    fields: list         # per bank: field index -> the new value of a tick
    cur_mask: Signal     # this step's spike bits in the result mask


class _Builder:
    """Builds the NFU's logic into ``m``, one job per method (see ``NFU.elaborate``).

    The latched state is four struct signals, written through their views and read
    through ``flat`` ones (one slice per field): ``operation`` (the accepted
    instruction), ``step`` (the position of the running operation), ``span`` (the
    ranges SETUP resolved) and ``pipe`` (what the step issued last cycle needs when
    its data arrive). A builder returns what the next ones need as a small record
    (``_Ranges``, ``_Issue``, ``_Tick``), or, for values many later builders read,
    sets attributes its docstring names ("Provides ...").
    """

    def __init__(self, nfu: NFU):
        self.nfu = nfu
        self.c = c = nfu.config
        self.m = Module()
        self.port = nfu.port
        self.lanes, self.lane_bits = c.lanes, _log2(c.lanes)
        L, lb = self.lanes, self.lane_bits
        self.col_addr_bits = _log2(c.syn_cols // L)   # synapse-bank addresses per row
        self.count_bits = max(c.neurons, c.syn_rows, MASK_BITS).bit_length() + 1
        cb = self.count_bits
        self.phase = Signal(Phase, name="phase")
        self.in_setup = self.phase == Phase.SETUP
        self.in_run = self.phase == Phase.RUN
        # Registers that change together are fields of one signal (pysim updates each
        # signal of a clocked process at every edge, so fewer signals run faster).
        self.operation = Signal(data.StructLayout({
            "op": Op, "field": 3, "rs1": 32, "rs2": 32, "tag": 5, "imm": 12}), name="operation")
        # group: lane group (tick, clear, prop, elig) or row block (reward); pre_row: pre
        # row within a group (elig); more: a step remains to be issued; spikes_left:
        # mask bits still to propagate (prop); mask: spikes so far (tick)
        self.step = Signal(data.StructLayout({
            "group": cb, "pre_row": 6, "more": 1, "spikes_left": MASK_BITS,
            "mask": MASK_BITS}), name="step")
        # n counts neurons (tick, clear) or pre rows (elig, reward); get_bank/get_ok: where a
        # get's row is and whether it exists
        self.span = Signal(data.StructLayout({
            "n": cb, "post": cb, "groups": cb, "pre_base": 16, "post_base": 16, "w_base": 16,
            "j": 24, "bits": MASK_BITS, "get_bank": max(1, lb), "get_ok": 1}), name="span")
        rows_n, rows_s = max(2, neuron_rows(c.neurons, L)), max(2, c.synapses // L)
        self.pipe = Signal(data.StructLayout({
            "valid": 1, "group": cb, "first": 1, "last": 1, "rot": max(1, lb),
            "pre_sel": max(1, lb), "active": L,
            "neuron_row": data.ArrayLayout(range(rows_n), L),
            "synapse_addr": data.ArrayLayout(range(rows_s), L)}), name="pipe")
        self.o, self.s = flat(self.operation), flat(self.step)
        self.r, self.p = flat(self.span), flat(self.pipe)
        self.acc = [Signal(signed(max(c.i_bits, c.w_bits + 6) + 2), name=f"acc{b}")
                    for b in range(L)]
        # the scalar registers by name, the layer descriptors by layer and field
        self.cfg = {reg.name: nfu.cfg[index] for index, reg in nfu.registers.items()
                    if reg.kind != "ro" and index < LAYER_BASE}
        self.layer_regs = [[nfu.cfg[LAYER_BASE + LAYER_STRIDE * layer + k]
                            for k in range(len(LAYER_FIELDS))] for layer in range(c.layers)]
        # the flags SETUP raises and the STATUS bits a cfgw clears
        self.set_range = Signal(name="set_range")
        self.set_cfg = Signal(name="set_cfg")
        self.set_layer = Signal(name="set_layer")
        self.status_clear = Signal(3, name="status_clear")

    # ---- helpers ----------------------------------------------------------------------
    def lane_of(self, b, rot):
        """Lane (offset within a group) held by bank b when lane 0 is in bank ``rot``."""
        L, lb = self.lanes, self.lane_bits
        return Const(b, max(1, lb)) if L == 1 else (b - rot)[:lb]

    def pick(self, values, b, rot):
        """values[(b + rot) % L]: the value, among per-bank values, that bank b needs."""
        return values[0] if self.lanes == 1 else Array(values)[(b + rot)[:self.lane_bits]]

    def ceil_groups(self, x):
        """ceil(x / LANES)."""
        return (x + (self.lanes - 1)) >> self.lane_bits

    def is_op(self, *ops):
        """The latched operation is one of ``ops``."""
        return _or([self.o.op == op for op in ops])

    # ---- memory ports -------------------------------------------------------------------
    def memory_ports(self):
        """A read and a write port on each bank's three memories. Provides ``ports``."""
        nfu, m = self.nfu, self.m
        self.ports = ports = _Ports([], [], [], [], [], [])
        for b in range(self.lanes):
            for name, mem, reads, writes in (
                    ("neurons", nfu.neuron_mem[b], ports.neuron_read, ports.neuron_write),
                    ("pre", nfu.pre_mem[b], ports.pre_read, ports.pre_write),
                    ("synapses", nfu.syn_mem[b], ports.synapse_read, ports.synapse_write)):
                m.submodules[f"{name}{b}"] = mem
                reads.append(mem.read_port())
                writes.append(mem.write_port(granularity=1))

    def decoder(self):
        """The operation and field of the offered instruction; ready while idle.
        Provides ``dec_op``, ``dec_field``."""
        m = self.m
        self.dec_op = Signal(Op, name="dec_op")
        self.dec_field = Signal(3, name="dec_field")
        m.submodules.decode = decoder = Module()
        decode_into(decoder, self.port.insn, self.dec_op, self.dec_field)
        m.d.comb += self.port.ready.eq(self.phase == Phase.IDLE)

    def base_addresses(self):
        """The neuron row each bank addresses (port A, and the writes of single ops and
        clear): the range base (rs1, or a layer's post base for prop/elig) plus the group.
        Provides ``bank_mods`` (per bank, the module of its addressing and write-port
        control), ``base_row``, ``base_bank`` (the bank of the base neuron), ``neuron_addr``."""
        o, L, lb = self.o, self.lanes, self.lane_bits
        self.bank_mods = []
        for b in range(L):
            self.m.submodules[f"bank{b}"] = bank_mod = Module()
            self.bank_mods.append(bank_mod)
        base = Mux((o.op == Op.PROP) | (o.op == Op.ELIG), self.r.post_base, o.rs1)
        self.base_row = base >> lb
        self.base_bank = base[:lb] if L > 1 else Const(0, 1)
        self.neuron_addr = [
            _wire(self.bank_mods[b], self.base_row + self.s.group
                  + (Const(b, 4) < self.base_bank), f"naddr{b}") for b in range(L)]

    # ---- ranges -------------------------------------------------------------------------
    def ranges(self) -> _Ranges:
        """Neuron ranges (tick: at most 32, clear: at most the memory) and the layer
        descriptor, in their own module: they change only when an operation is accepted.
        Provides ``ranges_module`` (for other values that change only with the registers)."""
        c, o, m = self.c, self.o, self.m
        N, cb = c.neurons, self.count_bits
        m.submodules.ranges = self.ranges_module = rm = Module()
        limit = Mux(o.op == Op.TICK, MASK_BITS, N)
        span_n = Signal(cb)
        with rm.If(o.rs1 < N):
            rm.d.comb += span_n.eq(min_max(o.rs2, 0, min_max(N - o.rs1, 0, limit)))
        is_reward = o.op == Op.REWARD
        layer_idx = Mux(is_reward, o.rs1[:8], o.rs1)
        layer_ok = _wire(rm, layer_idx < c.layers, "layer_ok")
        sel = layer_idx[:max(1, _log2(c.layers) + 1)]
        descriptor = {
            name: _wire(rm, Array([self.layer_regs[layer][k] for layer in range(c.layers)])[sel],
                        f"d_{name}")
            for k, name in enumerate(LAYER_FIELDS)}
        d = descriptor
        pre_avail = Mux(d["PRE_BASE"] < N, N - d["PRE_BASE"], 0)
        post_avail = Mux(d["POST_BASE"] < N, N - d["POST_BASE"], 0)
        row_avail = Mux(d["W_BASE"] < c.syn_rows, c.syn_rows - d["W_BASE"], 0)
        pre = Signal(cb)
        post = Signal(cb)
        with rm.If(layer_ok):
            rm.d.comb += [
                pre.eq(min_max(min_max(d["PRE_COUNT"], 0, MASK_BITS), 0,
                               min_max(pre_avail, 0, row_avail))),
                post.eq(min_max(min_max(d["POST_COUNT"], 0, c.syn_cols), 0, post_avail)),
            ]
        layer_range = _wire(rm, layer_ok & ((pre < d["PRE_COUNT"]) | (post < d["POST_COUNT"])),
                            "layer_range")
        j_now = o.rs1[8:32]
        reward_miss = _wire(rm, is_reward & layer_ok & (j_now >= post), "reward_miss")
        pre_eff = _wire(rm, Mux(reward_miss, 0, pre), "pre_eff")
        bits_now = _wire(rm, o.rs2 & ((Const(1, 1) << pre[:6]) - 1)[:MASK_BITS], "bits_now")
        return _Ranges(span_n, layer_ok, pre, post, descriptor, layer_range, reward_miss,
                       pre_eff, bits_now, j_now)

    def setup(self, ranges: _Ranges):
        """SETUP: latch the resolved ranges and the first step, raise the range flags."""
        c, o, m = self.c, self.o, self.m
        step, span, rg = self.step, self.span, ranges
        d = rg.descriptor
        with m.If(self.in_setup):
            with m.Switch(o.op):
                with m.Case(Op.TICK, Op.CLEAR):
                    m.d.comb += self.set_range.eq(rg.span_n < o.rs2)
                    m.d.sync += [span.n.eq(rg.span_n), span.groups.eq(self.ceil_groups(rg.span_n)),
                                 step.more.eq(rg.span_n != 0), step.mask.eq(0)]
                with m.Case(Op.PROP, Op.ELIG, Op.REWARD):
                    m.d.comb += [self.set_layer.eq(~rg.layer_ok),
                                 self.set_range.eq(rg.layer_range | rg.reward_miss)]
                    m.d.sync += [span.n.eq(rg.pre_eff), span.post.eq(rg.post),
                                 span.pre_base.eq(d["PRE_BASE"]),
                                 span.post_base.eq(d["POST_BASE"]), span.w_base.eq(d["W_BASE"]),
                                 span.j.eq(rg.j_now), span.bits.eq(rg.bits_now),
                                 step.spikes_left.eq(rg.bits_now)]
                    post_groups = self.ceil_groups(rg.post)
                    with m.Switch(o.op):
                        with m.Case(Op.PROP):
                            m.d.sync += [span.groups.eq(post_groups),
                                         step.more.eq((rg.bits_now != 0) & (rg.post != 0))]
                        with m.Case(Op.ELIG):
                            m.d.sync += [span.groups.eq(post_groups),
                                         step.more.eq((rg.pre != 0) & (rg.post != 0))]
                        with m.Case(Op.REWARD):
                            m.d.sync += [span.groups.eq(self.ceil_groups(rg.pre_eff)),
                                         step.more.eq(rg.pre_eff != 0)]
                with m.Case(Op.GET_N, Op.SET_N, Op.INJECT):
                    m.d.comb += self.set_range.eq(o.rs1 >= c.neurons)
                    m.d.sync += step.more.eq(0)
                with m.Case(Op.GET_S, Op.SET_S):
                    m.d.comb += self.set_range.eq(o.rs1 >= c.synapses)
                    m.d.sync += step.more.eq(0)
                with m.Default():
                    m.d.sync += step.more.eq(0)

    # ---- configuration access -----------------------------------------------------------
    def configuration_access(self):
        """nfu.cfgr / nfu.cfgw in SETUP, and the STATUS update with this cycle's flags.

        One clamp serves every register: the index selects its bounds and signedness.
        Provides ``cfg_value`` (what a cfgr reads)."""
        nfu, o, m = self.nfu, self.o, self.m
        m.submodules.cfg_clamp = cm = Module()
        c_lo, c_hi, c_signed = Signal(signed(33)), Signal(signed(33)), Signal()
        with cm.Switch(o.imm):
            for index, reg in nfu.registers.items():
                if reg.kind == "rw":
                    with cm.Case(index):
                        cm.d.comb += [c_lo.eq(reg.lo), c_hi.eq(reg.hi), c_signed.eq(reg.signed)]
        c_in = _wire(cm, Mux(c_signed, o.rs1.as_signed(), o.rs1), "cfg_in")
        c_clamped = _wire(cm, min_max(c_in, c_lo, c_hi), "cfg_clamped")
        c_changed = _wire(cm, c_clamped != c_in, "cfg_changed")
        self.cfg_value = Signal(32, name="cfg_value")
        with m.If(self.in_setup & ((o.op == Op.CFGR) | (o.op == Op.CFGW))):
            with m.Switch(o.imm):
                for index, reg in nfu.registers.items():
                    with m.Case(index):
                        if reg.kind == "ro":
                            m.d.comb += [self.cfg_value.eq(reg.reset),
                                         self.set_cfg.eq(o.op == Op.CFGW)]
                            continue
                        sig = nfu.cfg[index]
                        m.d.comb += self.cfg_value.eq(sig)
                        with m.If(o.op == Op.CFGW):
                            if reg.kind == "w1c":
                                m.d.comb += self.status_clear.eq(o.rs1[:3])
                            else:
                                m.d.sync += sig.eq(c_clamped)
                                m.d.comb += self.set_cfg.eq(c_changed)
                with m.Default():
                    m.d.comb += self.set_cfg.eq(1)
        status = self.cfg["STATUS"]
        flags = (Mux(self.set_range, STATUS_RANGE, 0) | Mux(self.set_cfg, STATUS_CFG, 0)
                 | Mux(self.set_layer, STATUS_LAYER, 0))
        with m.If(self.in_setup):
            m.d.sync += status.eq((status & ~self.status_clear) | flags)

    # ---- issue --------------------------------------------------------------------------
    def issue(self) -> _Issue:
        """RUN with a step left: issue the step (its reads), advance the step state and
        latch in ``pipe`` what the step's data will need in the next cycle. Provides
        ``pre_now`` (the pre neuron of an elig step)."""
        o, s, r, m = self.o, self.s, self.r, self.m
        L, lb = self.lanes, self.lane_bits
        step, pipe = self.step, self.pipe
        issuing = self.in_run & s.more
        last_issue = Signal()
        clear_write = Signal()
        # the synapse row a prop / elig step reads, and its bank rotation
        syn_row = Signal(16)
        syn_rot = Signal(max(1, lb))
        syn_addr = [Signal(range(max(2, self.c.synapses // L)), name=f"saddr{b}")
                    for b in range(L)]
        group_base = s.group * L
        active = Cat(*[(group_base + self.lane_of(b, self.base_bank)) < r.n for b in range(L)])
        post_active = Cat(*[(group_base + self.lane_of(b, self.base_bank)) < r.post
                            for b in range(L)])
        next_spike = Signal(6)               # lowest set bit of spikes_left (prop)
        for k in reversed(range(MASK_BITS)):
            with m.If(s.spikes_left[k]):
                m.d.comb += next_spike.eq(k)
        last_spike = (s.spikes_left & (s.spikes_left - 1)) == 0
        last_group = s.group + 1 >= r.groups
        pre_now = r.pre_base + s.pre_row
        m.d.comb += syn_rot.eq(syn_row[:lb] if L > 1 else 0)
        row_addr = (syn_row << self.col_addr_bits) + s.group
        for b in range(L):
            m.d.comb += syn_addr[b].eq(row_addr)
        m.d.sync += pipe.valid.eq(issuing & (o.op != Op.CLEAR))
        with m.If(issuing):
            m.d.sync += [pipe.group.eq(s.group)] + [
                pipe.neuron_row[b].eq(self.neuron_addr[b]) for b in range(L)]
            m.d.sync += [pipe.synapse_addr[b].eq(syn_addr[b]) for b in range(L)]
            with m.Switch(o.op):
                with m.Case(Op.TICK, Op.CLEAR):
                    m.d.comb += [last_issue.eq(last_group), clear_write.eq(o.op == Op.CLEAR)]
                    m.d.sync += [step.group.eq(s.group + 1), pipe.active.eq(active)]
                with m.Case(Op.PROP):
                    m.d.comb += [syn_row.eq(r.w_base + next_spike),
                                 last_issue.eq(last_group & last_spike)]
                    rot = (syn_rot - self.base_bank)[:lb] if L > 1 else 0
                    m.d.sync += [pipe.first.eq(s.spikes_left == r.bits), pipe.last.eq(last_spike),
                                 pipe.rot.eq(rot), pipe.active.eq(post_active)]
                    with m.If(last_spike):
                        m.d.sync += [step.spikes_left.eq(r.bits), step.group.eq(s.group + 1)]
                    with m.Else():
                        m.d.sync += step.spikes_left.eq(s.spikes_left & (s.spikes_left - 1))
                with m.Case(Op.ELIG):
                    last_row = s.pre_row + 1 >= r.n
                    m.d.comb += [syn_row.eq(r.w_base + s.pre_row),
                                 last_issue.eq(last_group & last_row)]
                    rot = (self.base_bank - syn_rot)[:lb] if L > 1 else 0
                    m.d.sync += [pipe.rot.eq(rot),
                                 pipe.pre_sel.eq(pre_now[:lb] if L > 1 else 0),
                                 pipe.active.eq(Cat(*[(group_base + self.lane_of(b, syn_rot))
                                                      < r.post for b in range(L)]))]
                    with m.If(last_row):
                        m.d.sync += [step.pre_row.eq(0), step.group.eq(s.group + 1)]
                    with m.Else():
                        m.d.sync += step.pre_row.eq(s.pre_row + 1)
                with m.Case(Op.REWARD):
                    # column j of LANES consecutive pre rows, one per bank
                    skew = (r.w_base + r.j)[:lb] if L > 1 else 0
                    col_addr = r.j >> lb
                    acts = []
                    for b in range(L):
                        lane = self.lane_of(b, skew)
                        row_b = r.w_base + group_base + lane
                        m.d.comb += syn_addr[b].eq((row_b << self.col_addr_bits) + col_addr)
                        acts.append((group_base + lane) < r.n)
                    m.d.comb += last_issue.eq(last_group)
                    m.d.sync += [step.group.eq(s.group + 1), pipe.active.eq(Cat(*acts))]
            with m.If(last_issue):
                m.d.sync += step.more.eq(0)
        self.pre_now = pre_now
        return _Issue(last_issue, clear_write, active, syn_addr)

    def read_addresses(self, issue: _Issue):
        """Port A / port B / synapse read addresses. An idle unit reads nothing (an
        operation's first read is in SETUP), which spares pysim the reads while idle.
        Provides the get/set synapse address (``synapse_bank``, ``synapse_single``), the
        fields read per bank (``neuron_data``, ``synapse_data``, ``pre_data``: field ->
        bank -> value) and ``processing`` (the data of an issued step are here)."""
        c, o, m, ports = self.c, self.o, self.m, self.ports
        L, lb = self.lanes, self.lane_bits
        reading = _wire(m, self.phase != Phase.IDLE, "reading")
        for b in range(L):
            self.bank_mods[b].d.comb += [
                ports.neuron_read[b].addr.eq(self.neuron_addr[b]),
                ports.neuron_read[b].en.eq(reading),
                ports.pre_read[b].addr.eq(self.pre_now >> lb),
                ports.pre_read[b].en.eq(reading)]
        # synapse address of get/set: row = index / C, col = index % C
        s_row = o.rs1 >> _log2(c.syn_cols)
        s_col = o.rs1[:_log2(c.syn_cols)]
        self.synapse_bank = (s_row + s_col)[:lb] if L > 1 else Const(0, 1)
        self.synapse_single = (s_row << self.col_addr_bits) + (s_col >> lb)
        for b in range(L):
            self.bank_mods[b].d.comb += [
                ports.synapse_read[b].addr.eq(Mux(self.in_setup, self.synapse_single,
                                                  issue.synapse_addr[b])),
                ports.synapse_read[b].en.eq(reading)]
        nfu = self.nfu
        self.neuron_data = list(zip(*[nfu.neuron_row.unpack(p.data) for p in ports.neuron_read],
                                  strict=True))
        self.synapse_data = list(zip(*[nfu.syn_row.unpack(p.data) for p in ports.synapse_read],
                                  strict=True))
        self.pre_data = list(zip(*[nfu.pre_row.unpack(p.data) for p in ports.pre_read],
                                  strict=True))
        self.processing = self.in_run & self.p.valid

    # ---- lane tick ----------------------------------------------------------------------
    def lane_tick(self) -> _Tick:
        """Per lane, the tick of the neuron whose row arrived: leak, drive, threshold,
        reset (to V_RESET, or by subtraction with RESET_MODE 1), traces and count; and
        the step's bits of the spike mask. Provides ``lane_syn`` (the lanes' synapse
        modules)."""
        nfu, m, p, o, cfg = self.nfu, self.m, self.p, self.o, self.cfg
        L = self.lanes
        lo = [lo for lo, _ in nfu.neuron_ranges]
        hi = [hi for _, hi in nfu.neuron_ranges]
        # what a spike subtracts in RESET_MODE 1; it changes only with a cfgw
        reset_step = _wire(self.ranges_module, cfg["V_TH"] - cfg["V_RESET"], "reset_step")
        self.lane_syn = []
        tick_modules = []
        for b in range(L):
            m.submodules[f"tick{b}"] = tk = Module()
            m.submodules[f"syn{b}"] = sy = Module()
            tick_modules.append(tk)
            self.lane_syn.append(sy)
        fields, spike_bits = [], []
        for b in range(L):
            tk = tick_modules[b]
            v, cur, tr, dc, bias, cnt = (self.neuron_data[f][b] for f in (V, I, TR, DEC, BIAS, CNT))
            vrest = cfg["V_REST"]
            cur_new = leak(cur, cfg["K_I"])
            drive = rshr(cur_new + bias, cfg["K_IV"])
            v_new = min_max(vrest + leak(v - vrest, cfg["K_V"]) + drive, lo[V], hi[V])
            spike = _wire(tk, v_new >= cfg["V_TH"], f"spike{b}")
            tr_new = leak(tr, cfg["K_TR"])
            dc_new = leak(dc, cfg["K_DEC"])
            v_reset = Mux(cfg["RESET_MODE"], min_max(v_new - reset_step, lo[V], hi[V]),
                          cfg["V_RESET"])
            outputs = {
                V: Mux(spike, v_reset, v_new), I: cur_new,
                TR: Mux(spike, min_max(tr_new + cfg["A_TR"], 0, hi[TR]), tr_new),
                DEC: Mux(spike, min_max(dc_new + cfg["A_DEC"], 0, hi[DEC]), dc_new),
                SPK: spike, CNT: Mux(spike, min_max(cnt + 1, 0, hi[CNT]), cnt)}
            fields.append({f: _wire(tk, e, f"tick{b}_{NEURON_FIELDS[f]}")
                           for f, e in outputs.items()})
            spike_bits.append(spike & p.active[b])
        cur_mask = Signal(MASK_BITS)
        new_bits = 0
        for b in range(L):
            lane = self.lane_of(b, self.base_bank)
            new_bits = new_bits | (spike_bits[b] << (p.group * L + lane)[:5])
        with m.If(self.processing & (o.op == Op.TICK)):
            m.d.comb += cur_mask.eq(new_bits)
            m.d.sync += self.step.mask.eq(self.s.mask | cur_mask)
        return _Tick(fields, cur_mask)

    # ---- neuron writes ------------------------------------------------------------------
    def neuron_writes(self, tick: _Tick, issue: _Issue):
        """The neuron-row writes of set, inject, clear, tick and prop, and the presynaptic
        copy of the trace and spike fields; prop's per-lane current accumulation.
        Provides ``set_value`` (the clamped value of a set), ``strobes`` (the module of
        the write strobes), ``w_set_s``, ``w_elig``, ``w_reward`` and ``field_hot``."""
        c, nfu, m, o, p, cfg = self.c, self.nfu, self.m, self.o, self.p, self.cfg
        N, L = c.neurons, self.lanes
        lo = [lo for lo, _ in nfu.neuron_ranges]
        hi = [hi for _, hi in nfu.neuron_ranges]
        # one clamp serves every field write: the operation and field select the bounds
        m.submodules.set_clamp = fm = Module()
        f_lo, f_hi, f_signed = Signal(signed(33)), Signal(signed(33)), Signal()
        with fm.If(o.op == Op.SET_S):
            with fm.Switch(o.field):
                for f, (f_min, f_max) in enumerate(c.synapse_field_ranges()):
                    with fm.Case(f):
                        fm.d.comb += [f_lo.eq(f_min), f_hi.eq(f_max), f_signed.eq(1)]
        with fm.Else():
            with fm.Switch(o.field):
                for f in range(len(NEURON_FIELDS)):
                    with fm.Case(f):
                        fm.d.comb += [f_lo.eq(lo[f]), f_hi.eq(hi[f]), f_signed.eq(lo[f] < 0)]
        self.set_value = set_value = _wire(
            fm, min_max(Mux(f_signed, o.rs2.as_signed(), o.rs2), f_lo, f_hi), "set_value")
        inject_value = _wire(fm, min_max(rshr(o.rs2.as_signed(), cfg["IN_SHIFT"]), lo[BIAS],
                                         hi[BIAS]), "inject_value")

        # write strobes, decided once for all banks (each bank only ANDs its own selects)
        m.submodules.strobes = self.strobes = sm = Module()
        in_setup, processing = self.in_setup, self.processing
        w_set_n = _wire(sm, in_setup & (o.op == Op.SET_N) & (o.rs1 < N), "w_set_n")
        w_inject = _wire(sm, in_setup & (o.op == Op.INJECT) & (o.rs1 < N), "w_inject")
        self.w_set_s = _wire(sm, in_setup & (o.op == Op.SET_S) & (o.rs1 < c.synapses), "w_set_s")
        w_tick = _wire(sm, processing & (o.op == Op.TICK), "w_tick")
        w_prop = _wire(sm, processing & (o.op == Op.PROP), "w_prop")
        w_prop_last = _wire(sm, w_prop & p.last, "w_prop_last")
        self.w_elig = _wire(sm, processing & (o.op == Op.ELIG), "w_elig")
        self.w_reward = _wire(sm, processing & (o.op == Op.REWARD), "w_reward")
        self.field_hot = field_hot = _wire(sm, Const(1, 1) << o.field, "field_hot")
        here_n = _wire(sm, Const(1, 1) << self.base_bank if L > 1 else Const(1, 1), "here_n")
        active = _wire(sm, issue.active, "n_act")
        clear_write = issue.clear_write
        for b in range(L):
            bk = self.bank_mods[b]
            # prop: accumulate the selected weights per post neuron, saturate once
            w_lane = self.pick(self.synapse_data[W], b, p.rot)
            total = _wire(self.lane_syn[b], Mux(p.first, self.neuron_data[I][b], self.acc[b])
                          + w_lane, f"sum{b}")
            with bk.If(w_prop):
                bk.d.sync += self.acc[b].eq(total)
            enables, values = [], []
            for f in range(len(NEURON_FIELDS)):
                selects = [w_set_n & here_n[b] & field_hot[f]]
                value = set_value
                if f == BIAS:
                    selects.append(w_inject & here_n[b])
                    value = Mux(w_inject, inject_value, value)
                else:
                    selects += [clear_write & active[b], w_tick & p.active[b]]
                    value = Mux(clear_write, cfg["V_REST"] if f == V else 0, value)
                    value = Mux(w_tick, tick.fields[b][f], value)
                if f == I:
                    selects.append(w_prop_last & p.active[b])
                    value = Mux(w_prop, min_max(total, lo[I], hi[I]), value)
                enables.append(_or(selects))
                values.append(value)
            # tick and prop write from the pipeline registers, every other write in SETUP
            # or at issue (no two kinds in one cycle, so the fields share one address)
            addr = Mux(w_tick | w_prop, p.neuron_row[b], self.neuron_addr[b])
            write, pre_write = self.ports.neuron_write[b], self.ports.pre_write[b]
            bk.d.comb += [write.en.eq(nfu.neuron_row.enable(bk, enables)), write.addr.eq(addr),
                          write.data.eq(nfu.neuron_row.pack(values)),
                          pre_write.en.eq(nfu.pre_row.enable(bk, [enables[TR], enables[SPK]])),
                          pre_write.addr.eq(addr),
                          pre_write.data.eq(nfu.pre_row.pack([values[TR], values[SPK]]))]

    # ---- synapse writes -----------------------------------------------------------------
    def synapse_writes(self):
        """The synapse-row writes of set, elig (the STDP update) and reward."""
        c, nfu, m, o, p, cfg = self.c, self.nfu, self.m, self.o, self.p, self.cfg
        L = self.lanes
        e_lo, e_hi = c.signed_range(c.e_bits)
        m.submodules.pre = pre_mod = Module()
        tr_pre = self.pick(self.pre_data[0], 0, p.pre_sel)
        spk_pre = _wire(pre_mod, self.pick(self.pre_data[1], 0, p.pre_sel), "spk_pre")
        es = cfg["E_SHIFT"]
        pot = _wire(pre_mod, rshr(cfg["A_PLUS"] * tr_pre, es), "pot")
        r_lo, r_hi = c.signed_range(c.reward_bits)
        # clamped to reward_bits, so the narrow field is exact: R * e then fits one DSP
        reward = _wire(pre_mod, min_max(o.rs2.as_signed(), r_lo, r_hi)[:c.reward_bits].as_signed(),
                       "reward_r")
        sm = self.strobes
        here_s = _wire(sm, Const(1, 1) << self.synapse_bank if L > 1 else Const(1, 1), "here_s")
        s_addr = _wire(sm, self.synapse_single, "s_addr")
        for b in range(L):
            bk = self.bank_mods[b]
            tr_post = self.pick(self.neuron_data[TR], b, p.rot)
            spk_post = self.pick(self.neuron_data[SPK], b, p.rot)
            dep = rshr(cfg["A_MINUS"] * tr_post, es)
            e_old = self.synapse_data[E][b]
            e_new = _wire(self.lane_syn[b], min_max(leak(e_old, cfg["K_E"]) + Mux(spk_post, pot, 0)
                                                    - Mux(spk_pre, dep, 0), e_lo, e_hi),
                          f"e_new{b}")
            reward_step = rshr(reward * e_old, cfg["LR_SHIFT"])
            w_new = _wire(self.lane_syn[b], min_max(self.synapse_data[W][b] + reward_step,
                                                    cfg["W_MIN"], cfg["W_MAX"]), f"w_new{b}")
            set_here = self.w_set_s & here_s[b]
            w_en = (set_here & self.field_hot[W]) | (self.w_reward & p.active[b])
            e_en = (set_here & self.field_hot[E]) | (self.w_elig & p.active[b])
            write = self.ports.synapse_write[b]
            bk.d.comb += [
                write.en.eq(nfu.syn_row.enable(bk, [w_en, e_en])),
                write.addr.eq(Mux(self.w_reward | self.w_elig, p.synapse_addr[b], s_addr)),
                write.data.eq(nfu.syn_row.pack([Mux(self.w_reward, w_new, self.set_value),
                                                Mux(self.w_elig, e_new, self.set_value)])),
            ]

    # ---- results ------------------------------------------------------------------------
    def results(self, ranges: _Ranges, tick: _Tick, issue: _Issue):
        """The result of a tick (mask), get (field), cfgr (register) and when it is done.
        Provides ``done``."""
        c, m, o, r, port = self.c, self.m, self.o, self.r, self.port
        span = self.span
        with m.If(self.in_setup):
            m.d.sync += [span.get_bank.eq(Mux(o.op == Op.GET_S, self.synapse_bank,
                                              self.base_bank)),
                         span.get_ok.eq(Mux(o.op == Op.GET_S, o.rs1 < c.synapses,
                                            o.rs1 < c.neurons))]
        get_n = Signal(32)
        get_s = Signal(32)
        with m.Switch(o.field):
            for f in range(len(NEURON_FIELDS)):
                with m.Case(f):
                    m.d.comb += get_n.eq(self.pick(self.neuron_data[f], 0, r.get_bank))
        with m.Switch(o.field):
            for f in range(len(SYNAPSE_FIELDS)):
                with m.Case(f):
                    m.d.comb += get_s.eq(self.pick(self.synapse_data[f], 0, r.get_bank))
        single = self.is_op(Op.SET_N, Op.SET_S, Op.INJECT, Op.CFGR, Op.CFGW)
        self.done = done = Signal(name="done")
        m.d.comb += done.eq(
            (self.in_setup & (single | ((o.op == Op.CLEAR) & (ranges.span_n == 0))))
            | (self.in_run & Mux(o.op == Op.CLEAR, issue.last_issue, ~self.s.more)))
        with m.Switch(o.op):
            with m.Case(Op.TICK):
                m.d.comb += port.result.eq(self.s.mask | tick.cur_mask)
            with m.Case(Op.GET_N):
                m.d.comb += port.result.eq(Mux(r.get_ok, get_n, 0))
            with m.Case(Op.GET_S):
                m.d.comb += port.result.eq(Mux(r.get_ok, get_s, 0))
            with m.Case(Op.CFGR):
                m.d.comb += port.result.eq(self.cfg_value)
        m.d.comb += [
            port.result_valid.eq(done),
            port.result_tag.eq(o.tag),
            port.result_write.eq(self.is_op(Op.TICK, Op.GET_N, Op.GET_S, Op.CFGR)),
        ]

    # ---- control ------------------------------------------------------------------------
    def control(self):
        """IDLE -> SETUP on an offered instruction (latching it), SETUP -> RUN or IDLE,
        RUN -> IDLE when done."""
        m, port, phase, operation, step = self.m, self.port, self.phase, self.operation, self.step
        with m.Switch(phase):
            with m.Case(Phase.IDLE):
                with m.If(port.valid):
                    m.d.sync += [phase.eq(Phase.SETUP), operation.op.eq(self.dec_op),
                                 operation.field.eq(self.dec_field), operation.rs1.eq(port.rs1),
                                 operation.rs2.eq(port.rs2), operation.tag.eq(port.tag),
                                 operation.imm.eq(port.insn[20:32]), step.group.eq(0),
                                 step.pre_row.eq(0)]
            with m.Case(Phase.SETUP):
                with m.If(self.done):
                    m.d.sync += phase.eq(Phase.IDLE)
                with m.Else():
                    m.d.sync += phase.eq(Phase.RUN)
            with m.Case(Phase.RUN):
                with m.If(self.done):
                    m.d.sync += phase.eq(Phase.IDLE)
