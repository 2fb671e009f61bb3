"""The NFU component: configuration registers, banked neuron/synapse memories, datapath, control.

Timing contract (docs/hardware.md): an operation accepted in cycle 0 (``valid & ready``)
raises ``result_valid`` for one cycle in cycle ``latency``, the value of the row's
latency formula in docs/isa.md; all its state updates are visible from cycle
``latency + 1``, when the unit is ready again. Cycle 1 (SETUP) resolves ranges and
does single-cycle work; multi-cycle operations then run one step per cycle in RUN,
reading memories in the step's cycle and computing/writing in the next.
"""

from amaranth import Array, Cat, Const, Module, Mux, Signal, Value, signed, unsigned
from amaranth.lib import data, enum, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In

from spikekal.hw.core.layouts import NFUPort

from spikekal.hw.nfu.arith import leak, min_max, rshr
from spikekal.hw.nfu.banks import neuron_rows
from spikekal.hw.nfu.decode import Op, decode_into
from spikekal.hw.nfu.rows import PackedRow
from spikekal.isa.table import NEURON_FIELDS, NEURON_SCHEMA, SYNAPSE_FIELDS, SYNAPSE_SCHEMA
from spikekal.nfu.config import (BIAS, CNT, DEC, MASK_BITS, SPK, TR, E, I, NFUConfig, V,
                                 W)
from spikekal.nfu.registers import (LAYER_BASE, LAYER_FIELDS, LAYER_STRIDE, STATUS_CFG,
                                    STATUS_LAYER, STATUS_RANGE, index_of, register_map)



class Phase(enum.Enum, shape=2):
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


def _registers(name, fields):
    """The fields (in order) of one signal named ``name`` with a struct of ``fields``."""
    sig = Signal(data.StructLayout(fields), name=name)
    return [sig[field] for field in fields]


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
        n_ranges = c.neuron_field_ranges()
        n_shapes = [_field_shape(c, f) for f in NEURON_SCHEMA]
        self.neuron_ranges = n_ranges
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

    def _r(self, name):
        """The register signal of configuration register ``name``."""
        return self.cfg[index_of(name)]

    def elaborate(self, platform):
        c = self.config
        L, lb = c.lanes, _log2(c.lanes)
        C = c.syn_cols
        lcl = _log2(C // L)          # log2 of synapse-bank addresses per row
        N = c.neurons
        m = Module()
        p = self.port

        # ---- memories and ports ----------------------------------------------------
        # per bank: port A (neuron_mem), port B (pre_mem), synapse port (syn_mem), one
        # write port each (enables per field, see PackedRow)
        rd_a, rd_b, rd_s, wr_n, wr_pre, wr_s = [], [], [], [], [], []
        for b in range(L):
            for name, mem, row, reads, writes in (
                    ("neurons", self.neuron_mem[b], self.neuron_row, rd_a, wr_n),
                    ("pre", self.pre_mem[b], self.pre_row, rd_b, wr_pre),
                    ("synapses", self.syn_mem[b], self.syn_row, rd_s, wr_s)):
                m.submodules[f"{name}{b}"] = mem
                reads.append(mem.read_port())
                writes.append(mem.write_port(granularity=1))

        # ---- latched operation ---------------------------------------------------
        # Registers that change together are fields of one signal (pysim updates each
        # signal of a clocked process at every edge, so fewer signals run faster).
        phase = Signal(Phase)
        op, field, rs1, rs2, tag, imm = _registers("operation", {
            "op": Op, "field": 3, "rs1": 32, "rs2": 32, "tag": 5, "imm": 12})
        dec_op = Signal(Op)
        dec_field = Signal(3)
        m.submodules.decode = decoder = Module()
        decode_into(decoder, p.insn, dec_op, dec_field)
        m.d.comb += p.ready.eq(phase == Phase.IDLE)

        # ---- step state -----------------------------------------------------------
        count_bits = max(N, c.syn_rows, MASK_BITS).bit_length() + 1
        # g: lane group (tick, clear, prop, elig) or row block (reward); i: pre row within
        # a group (elig); more: a step remains to be issued; rem: spikes left (prop);
        # mask_r: spikes so far (tick)
        g, i, more, rem, mask_r = _registers("step", {
            "g": count_bits, "i": 6, "more": 1, "rem": MASK_BITS, "mask": MASK_BITS})
        # the ranges resolved in SETUP: n_r counts neurons (tick, clear) or pre rows
        # (elig, reward); get_bank/get_ok: where a get's row is and whether it exists
        n_r, post_r, groups_r, pb_r, qb_r, wb_r, j_r, bits_r, get_bank, get_ok = _registers(
            "span", {"n": count_bits, "post": count_bits, "groups": count_bits,
                     "pre_base": 16, "post_base": 16, "w_base": 16, "j": 24,
                     "bits": MASK_BITS, "get_bank": max(1, lb), "get_ok": 1})
        acc = [Signal(signed(max(c.i_bits, c.w_bits + 6) + 2), name=f"acc{b}") for b in range(L)]

        # pipeline registers: what the step issued last cycle needs when its data arrives
        rows_n, rows_s = max(2, neuron_rows(N, L)), max(2, c.synapses // L)
        pv, g_p, first_p, last_p, rot_p, psel_p, act_p, nrow_p, saddr_p = _registers(
            "pipe", {"valid": 1, "g": count_bits, "first": 1, "last": 1, "rot": max(1, lb),
                     "psel": max(1, lb), "act": L,
                     "nrow": data.ArrayLayout(range(rows_n), L),
                     "saddr": data.ArrayLayout(range(rows_s), L)})

        # ---- configuration values ------------------------------------------------
        cfg = {name: self._r(name) for name in (
            "STATUS", "K_V", "K_I", "K_IV", "K_TR", "K_DEC", "K_E", "V_TH", "V_RESET", "V_REST",
            "IN_SHIFT", "A_TR", "A_DEC", "A_PLUS", "A_MINUS", "E_SHIFT", "LR_SHIFT",
            "W_MIN", "W_MAX")}
        layer_regs = [[self.cfg[LAYER_BASE + LAYER_STRIDE * layer + k]
                       for k in range(len(LAYER_FIELDS))] for layer in range(c.layers)]

        def lane_of(b, rot):
            """Lane (offset within a group) held by bank b when lane 0 is in bank ``rot``."""
            return Const(b, max(1, lb)) if L == 1 else (b - rot)[:lb]

        def pick(values, b, rot):
            """values[(b + rot) % L]: the value, among per-bank values, that bank b needs."""
            return values[0] if L == 1 else Array(values)[(b + rot)[:lb]]

        # per-bank addressing and write-port control, one module per bank
        bank_mods = []
        for b in range(L):
            m.submodules[f"bank{b}"] = bank_mod = Module()
            bank_mods.append(bank_mod)

        # ---- neuron addresses (port A, writes of single ops and clear) ------------
        nbase = Mux((op == Op.PROP) | (op == Op.ELIG), qb_r, rs1)
        nq = nbase >> lb
        nr = nbase[:lb] if L > 1 else Const(0, 1)
        naddr = [_wire(bank_mods[b], nq + g + (Const(b, 4) < nr), f"naddr{b}") for b in range(L)]

        # ---- setup: ranges, flags ------------------------------------------------
        set_range, set_cfg, set_layer = Signal(), Signal(), Signal()
        status_clear = Signal(3)
        in_setup = phase == Phase.SETUP
        in_run = phase == Phase.RUN

        # neuron ranges (tick: at most 32, clear: at most the memory) and the layer
        # descriptor, in their own module: they change only when an operation is accepted
        m.submodules.ranges = rm = Module()
        limit = Mux(op == Op.TICK, MASK_BITS, N)
        span_n = Signal(count_bits)
        with rm.If(rs1 < N):
            rm.d.comb += span_n.eq(min_max(rs2, 0, min_max(N - rs1, 0, limit)))
        is_reward = op == Op.REWARD
        layer_idx = Mux(is_reward, rs1[:8], rs1)
        layer_ok = _wire(rm, layer_idx < c.layers, "layer_ok")
        sel = layer_idx[:max(1, _log2(c.layers) + 1)]
        d_pb, d_pc, d_qb, d_qc, d_wb = (
            _wire(rm, Array([layer_regs[layer][k] for layer in range(c.layers)])[sel], f"d_{name}")
            for k, name in enumerate(LAYER_FIELDS))
        pre_avail = Mux(d_pb < N, N - d_pb, 0)
        post_avail = Mux(d_qb < N, N - d_qb, 0)
        row_avail = Mux(d_wb < c.syn_rows, c.syn_rows - d_wb, 0)
        pre = Signal(count_bits)
        post = Signal(count_bits)
        with rm.If(layer_ok):
            rm.d.comb += [
                pre.eq(min_max(min_max(d_pc, 0, MASK_BITS), 0, min_max(pre_avail, 0, row_avail))),
                post.eq(min_max(min_max(d_qc, 0, C), 0, post_avail)),
            ]
        layer_range = _wire(rm, layer_ok & ((pre < d_pc) | (post < d_qc)), "layer_range")
        j_now = rs1[8:32]
        reward_miss = _wire(rm, is_reward & layer_ok & (j_now >= post), "reward_miss")
        pre_eff = _wire(rm, Mux(reward_miss, 0, pre), "pre_eff")
        bits_now = _wire(rm, rs2 & ((Const(1, 1) << pre[:6]) - 1)[:MASK_BITS], "bits_now")

        def ceil_groups(x):
            """ceil(x / LANES)."""
            return (x + (L - 1)) >> lb

        post_groups = ceil_groups(post)
        with m.If(in_setup):
            with m.Switch(op):
                with m.Case(Op.TICK, Op.CLEAR):
                    m.d.comb += set_range.eq(span_n < rs2)
                    m.d.sync += [n_r.eq(span_n), groups_r.eq(ceil_groups(span_n)),
                                 more.eq(span_n != 0), mask_r.eq(0)]
                with m.Case(Op.PROP, Op.ELIG, Op.REWARD):
                    m.d.comb += [set_layer.eq(~layer_ok), set_range.eq(layer_range | reward_miss)]
                    m.d.sync += [n_r.eq(pre_eff), post_r.eq(post), pb_r.eq(d_pb), qb_r.eq(d_qb),
                                 wb_r.eq(d_wb), j_r.eq(j_now), bits_r.eq(bits_now),
                                 rem.eq(bits_now)]
                    with m.Switch(op):
                        with m.Case(Op.PROP):
                            m.d.sync += [groups_r.eq(post_groups),
                                         more.eq((bits_now != 0) & (post != 0))]
                        with m.Case(Op.ELIG):
                            m.d.sync += [groups_r.eq(post_groups),
                                         more.eq((pre != 0) & (post != 0))]
                        with m.Case(Op.REWARD):
                            m.d.sync += [groups_r.eq(ceil_groups(pre_eff)), more.eq(pre_eff != 0)]
                with m.Case(Op.GET_N, Op.SET_N, Op.INJECT):
                    m.d.comb += set_range.eq(rs1 >= N)
                    m.d.sync += more.eq(0)
                with m.Case(Op.GET_S, Op.SET_S):
                    m.d.comb += set_range.eq(rs1 >= c.synapses)
                    m.d.sync += more.eq(0)
                with m.Default():
                    m.d.sync += more.eq(0)

        # ---- configuration registers: cfgr / cfgw ---------------------------------
        # one clamp serves every register: the index selects its bounds and signedness
        m.submodules.cfg_clamp = cm = Module()
        c_lo, c_hi, c_signed = Signal(signed(33)), Signal(signed(33)), Signal()
        with cm.Switch(imm):
            for index, reg in self.registers.items():
                if reg.kind == "rw":
                    with cm.Case(index):
                        cm.d.comb += [c_lo.eq(reg.lo), c_hi.eq(reg.hi), c_signed.eq(reg.signed)]
        c_in = _wire(cm, Mux(c_signed, rs1.as_signed(), rs1), "cfg_in")
        c_clamped = _wire(cm, min_max(c_in, c_lo, c_hi), "cfg_clamped")
        c_changed = _wire(cm, c_clamped != c_in, "cfg_changed")
        cfg_value = Signal(32)
        with m.If(in_setup & ((op == Op.CFGR) | (op == Op.CFGW))):
            with m.Switch(imm):
                for index, reg in self.registers.items():
                    with m.Case(index):
                        if reg.kind == "ro":
                            m.d.comb += [cfg_value.eq(reg.reset), set_cfg.eq(op == Op.CFGW)]
                            continue
                        sig = self.cfg[index]
                        m.d.comb += cfg_value.eq(sig)
                        with m.If(op == Op.CFGW):
                            if reg.kind == "w1c":
                                m.d.comb += status_clear.eq(rs1[:3])
                            else:
                                m.d.sync += sig.eq(c_clamped)
                                m.d.comb += set_cfg.eq(c_changed)
                with m.Default():
                    m.d.comb += set_cfg.eq(1)
        status = cfg["STATUS"]
        flags = (Mux(set_range, STATUS_RANGE, 0) | Mux(set_cfg, STATUS_CFG, 0)
                 | Mux(set_layer, STATUS_LAYER, 0))
        with m.If(in_setup):
            m.d.sync += status.eq((status & ~status_clear) | flags)

        # ---- issue of a step (RUN & more) ------------------------------------------
        issue = in_run & more
        last_issue = Signal()
        clear_write = Signal()
        # read addresses default to the neuron range (port A) and the row-access synapse address
        s_row_issue = Signal(16)
        s_rot_issue = Signal(max(1, lb))
        saddr_issue = [Signal(range(max(2, c.synapses // L)), name=f"saddr{b}") for b in range(L)]
        n_act = Cat(*[(g * L + lane_of(b, nr)) < n_r for b in range(L)])
        post_act_n = Cat(*[(g * L + lane_of(b, nr)) < post_r for b in range(L)])
        idx = Signal(6)               # lowest set bit of rem (prop)
        for k in reversed(range(MASK_BITS)):
            with m.If(rem[k]):
                m.d.comb += idx.eq(k)
        last_spike = (rem & (rem - 1)) == 0
        last_group = g + 1 >= groups_r
        pre_now = pb_r + i
        m.d.comb += s_rot_issue.eq(s_row_issue[:lb] if L > 1 else 0)
        row_addr = (s_row_issue << lcl) + g
        for b in range(L):
            m.d.comb += saddr_issue[b].eq(row_addr)
        m.d.sync += pv.eq(issue & (op != Op.CLEAR))
        with m.If(issue):
            m.d.sync += [g_p.eq(g)] + [nrow_p[b].eq(naddr[b]) for b in range(L)]
            m.d.sync += [saddr_p[b].eq(saddr_issue[b]) for b in range(L)]
            with m.Switch(op):
                with m.Case(Op.TICK, Op.CLEAR):
                    m.d.comb += [last_issue.eq(last_group), clear_write.eq(op == Op.CLEAR)]
                    m.d.sync += [g.eq(g + 1), act_p.eq(n_act)]
                with m.Case(Op.PROP):
                    m.d.comb += [s_row_issue.eq(wb_r + idx),
                                 last_issue.eq(last_group & last_spike)]
                    rot = (s_rot_issue - nr)[:lb] if L > 1 else 0
                    m.d.sync += [first_p.eq(rem == bits_r), last_p.eq(last_spike),
                                 rot_p.eq(rot), act_p.eq(post_act_n)]
                    with m.If(last_spike):
                        m.d.sync += [rem.eq(bits_r), g.eq(g + 1)]
                    with m.Else():
                        m.d.sync += rem.eq(rem & (rem - 1))
                with m.Case(Op.ELIG):
                    last_row = i + 1 >= n_r
                    m.d.comb += [s_row_issue.eq(wb_r + i), last_issue.eq(last_group & last_row)]
                    rot = (nr - s_rot_issue)[:lb] if L > 1 else 0
                    m.d.sync += [rot_p.eq(rot), psel_p.eq(pre_now[:lb] if L > 1 else 0),
                                 act_p.eq(Cat(*[(g * L + lane_of(b, s_rot_issue)) < post_r
                                                for b in range(L)]))]
                    with m.If(last_row):
                        m.d.sync += [i.eq(0), g.eq(g + 1)]
                    with m.Else():
                        m.d.sync += i.eq(i + 1)
                with m.Case(Op.REWARD):
                    skew = (wb_r + j_r)[:lb] if L > 1 else 0
                    col_addr = j_r >> lb
                    acts = []
                    for b in range(L):
                        lane = lane_of(b, skew)
                        row_b = wb_r + g * L + lane
                        m.d.comb += saddr_issue[b].eq((row_b << lcl) + col_addr)
                        acts.append((g * L + lane) < n_r)
                    m.d.comb += last_issue.eq(last_group)
                    m.d.sync += [g.eq(g + 1), act_p.eq(Cat(*acts))]
            with m.If(last_issue):
                m.d.sync += more.eq(0)

        # port A / port B / synapse read addresses; an idle unit reads nothing (an
        # operation's first read is in SETUP), which spares pysim the reads while idle
        reading = _wire(m, phase != Phase.IDLE, "reading")
        for b in range(L):
            bank_mods[b].d.comb += [rd_a[b].addr.eq(naddr[b]), rd_a[b].en.eq(reading),
                                    rd_b[b].addr.eq(pre_now >> lb), rd_b[b].en.eq(reading)]
        # synapse address for get/set: row = index / C, col = index % C
        s_row = rs1 >> _log2(C)
        s_col = rs1[:_log2(C)]
        s_bank = (s_row + s_col)[:lb] if L > 1 else Const(0, 1)
        s_addr_single = (s_row << lcl) + (s_col >> lb)
        for b in range(L):
            bank_mods[b].d.comb += [
                rd_s[b].addr.eq(Mux(in_setup, s_addr_single, saddr_issue[b])),
                rd_s[b].en.eq(reading)]

        # ---- datapath: processing of the step issued last cycle -------------------
        ndata = list(zip(*[self.neuron_row.unpack(rd_a[b].data) for b in range(L)]))
        sdata = list(zip(*[self.syn_row.unpack(rd_s[b].data) for b in range(L)]))
        pre_data = list(zip(*[self.pre_row.unpack(rd_b[b].data) for b in range(L)]))
        proc = in_run & pv
        lo = [r[0] for r in self.neuron_ranges]
        hi = [r[1] for r in self.neuron_ranges]
        spike_bits = []
        tick_out = []
        lane_tick, lane_syn = [], []
        for b in range(L):
            m.submodules[f"tick{b}"] = tk = Module()
            m.submodules[f"syn{b}"] = sy = Module()
            lane_tick.append(tk), lane_syn.append(sy)
        for b in range(L):
            tk = lane_tick[b]
            v, cur, tr, dc, bias, cnt = (ndata[f][b] for f in (V, I, TR, DEC, BIAS, CNT))
            vrest = cfg["V_REST"]
            cur_new = leak(cur, cfg["K_I"])
            drive = rshr(cur_new + bias, cfg["K_IV"])
            v_new = min_max(vrest + leak(v - vrest, cfg["K_V"]) + drive, lo[V], hi[V])
            spike = v_new >= cfg["V_TH"]
            tr_new = leak(tr, cfg["K_TR"])
            dc_new = leak(dc, cfg["K_DEC"])
            spike = _wire(tk, spike, f"spike{b}")
            outputs = {
                V: Mux(spike, cfg["V_RESET"], v_new), I: cur_new,
                TR: Mux(spike, min_max(tr_new + cfg["A_TR"], 0, hi[TR]), tr_new),
                DEC: Mux(spike, min_max(dc_new + cfg["A_DEC"], 0, hi[DEC]), dc_new),
                SPK: spike, CNT: Mux(spike, min_max(cnt + 1, 0, hi[CNT]), cnt)}
            tick_out.append({f: _wire(tk, e, f"tick{b}_{NEURON_FIELDS[f]}")
                             for f, e in outputs.items()})
            spike_bits.append(spike & act_p[b])
        cur_mask = Signal(MASK_BITS)
        new_bits = 0
        for b in range(L):
            new_bits = new_bits | (spike_bits[b] << (g_p * L + lane_of(b, nr))[:5])
        with m.If(proc & (op == Op.TICK)):
            m.d.comb += cur_mask.eq(new_bits)
            m.d.sync += mask_r.eq(mask_r | cur_mask)

        # ---- neuron writes -------------------------------------------------------
        # one clamp serves every field write: the operation and field select the bounds
        m.submodules.set_clamp = fm = Module()
        f_lo, f_hi, f_signed = Signal(signed(33)), Signal(signed(33)), Signal()
        s_ranges = c.synapse_field_ranges()
        with fm.If(op == Op.SET_S):
            with fm.Switch(field):
                for f, (f_min, f_max) in enumerate(s_ranges):
                    with fm.Case(f):
                        fm.d.comb += [f_lo.eq(f_min), f_hi.eq(f_max), f_signed.eq(1)]
        with fm.Else():
            with fm.Switch(field):
                for f in range(len(NEURON_FIELDS)):
                    with fm.Case(f):
                        fm.d.comb += [f_lo.eq(lo[f]), f_hi.eq(hi[f]), f_signed.eq(lo[f] < 0)]
        set_value = _wire(fm, min_max(Mux(f_signed, rs2.as_signed(), rs2), f_lo, f_hi),
                          "set_value")
        inject_value = _wire(fm, min_max(rshr(rs2.as_signed(), cfg["IN_SHIFT"]), lo[BIAS],
                                         hi[BIAS]), "inject_value")

        # write strobes, decided once for all banks (each bank only ANDs its own selects)
        m.submodules.strobes = sm = Module()
        w_set_n = _wire(sm, in_setup & (op == Op.SET_N) & (rs1 < N), "w_set_n")
        w_inject = _wire(sm, in_setup & (op == Op.INJECT) & (rs1 < N), "w_inject")
        w_set_s = _wire(sm, in_setup & (op == Op.SET_S) & (rs1 < c.synapses), "w_set_s")
        w_tick = _wire(sm, proc & (op == Op.TICK), "w_tick")
        w_prop = _wire(sm, proc & (op == Op.PROP), "w_prop")
        w_prop_last = _wire(sm, w_prop & last_p, "w_prop_last")
        w_elig = _wire(sm, proc & (op == Op.ELIG), "w_elig")
        w_reward = _wire(sm, proc & (op == Op.REWARD), "w_reward")
        field_hot = _wire(sm, Const(1, 1) << field, "field_hot")
        here_n = _wire(sm, Const(1, 1) << nr if L > 1 else Const(1, 1), "here_n")
        n_act_s = _wire(sm, n_act, "n_act")
        for b in range(L):
            bk = bank_mods[b]
            # prop: accumulate the selected weights per post neuron, saturate once
            w_lane = pick(sdata[W], b, rot_p)
            total = _wire(lane_syn[b], Mux(first_p, ndata[I][b], acc[b]) + w_lane, f"sum{b}")
            with bk.If(w_prop):
                bk.d.sync += acc[b].eq(total)
            enables, values = [], []
            for f in range(len(NEURON_FIELDS)):
                selects = [w_set_n & here_n[b] & field_hot[f]]
                value = set_value
                if f == BIAS:
                    selects.append(w_inject & here_n[b])
                    value = Mux(w_inject, inject_value, value)
                else:
                    selects += [clear_write & n_act_s[b], w_tick & act_p[b]]
                    value = Mux(clear_write, cfg["V_REST"] if f == V else 0, value)
                    value = Mux(w_tick, tick_out[b][f], value)
                if f == I:
                    selects.append(w_prop_last & act_p[b])
                    value = Mux(w_prop, min_max(total, lo[I], hi[I]), value)
                enables.append(_or(selects))
                values.append(value)
            # tick and prop write from the pipeline registers, every other write in SETUP
            # or at issue (no two kinds in one cycle, so the fields share one address)
            addr = Mux(w_tick | w_prop, nrow_p[b], naddr[b])
            bk.d.comb += [wr_n[b].en.eq(self.neuron_row.enable(bk, enables)), wr_n[b].addr.eq(addr),
                          wr_n[b].data.eq(self.neuron_row.pack(values)),
                          wr_pre[b].en.eq(self.pre_row.enable(bk, [enables[TR], enables[SPK]])),
                          wr_pre[b].addr.eq(addr),
                          wr_pre[b].data.eq(self.pre_row.pack([values[TR], values[SPK]]))]

        # ---- synapse writes ------------------------------------------------------
        e_lo, e_hi = c.signed_range(c.e_bits)
        m.submodules.pre = pre_mod = Module()
        tr_pre = pick(pre_data[0], 0, psel_p)
        spk_pre = _wire(pre_mod, pick(pre_data[1], 0, psel_p), "spk_pre")
        es = cfg["E_SHIFT"]
        pot = _wire(pre_mod, rshr(cfg["A_PLUS"] * tr_pre, es), "pot")
        r_lo, r_hi = c.signed_range(c.reward_bits)
        # clamped to reward_bits, so the narrow field is exact: R * e then fits one DSP
        reward_r = _wire(pre_mod, min_max(rs2.as_signed(), r_lo, r_hi)[:c.reward_bits].as_signed(),
                         "reward_r")
        here_s = _wire(sm, Const(1, 1) << s_bank if L > 1 else Const(1, 1), "here_s")
        s_addr = _wire(sm, s_addr_single, "s_addr")
        for b in range(L):
            bk = bank_mods[b]
            tr_post = pick(ndata[TR], b, rot_p)
            spk_post = pick(ndata[SPK], b, rot_p)
            dep = rshr(cfg["A_MINUS"] * tr_post, es)
            e_old = sdata[E][b]
            e_new = _wire(lane_syn[b], min_max(leak(e_old, cfg["K_E"]) + Mux(spk_post, pot, 0)
                                               - Mux(spk_pre, dep, 0), e_lo, e_hi), f"e_new{b}")
            reward_step = rshr(reward_r * e_old, cfg["LR_SHIFT"])
            w_new = _wire(lane_syn[b], min_max(sdata[W][b] + reward_step, cfg["W_MIN"],
                                               cfg["W_MAX"]), f"w_new{b}")
            set_here = w_set_s & here_s[b]
            w_en = (set_here & field_hot[W]) | (w_reward & act_p[b])
            e_en = (set_here & field_hot[E]) | (w_elig & act_p[b])
            bk.d.comb += [
                wr_s[b].en.eq(self.syn_row.enable(bk, [w_en, e_en])),
                wr_s[b].addr.eq(Mux(w_reward | w_elig, saddr_p[b], s_addr)),
                wr_s[b].data.eq(self.syn_row.pack([Mux(w_reward, w_new, set_value),
                                                   Mux(w_elig, e_new, set_value)])),
            ]

        # ---- results -------------------------------------------------------------
        with m.If(in_setup):
            m.d.sync += [get_bank.eq(Mux(op == Op.GET_S, s_bank, nr)),
                         get_ok.eq(Mux(op == Op.GET_S, rs1 < c.synapses, rs1 < N))]
        get_n = Signal(32)
        get_s = Signal(32)
        with m.Switch(field):
            for f in range(len(NEURON_FIELDS)):
                with m.Case(f):
                    m.d.comb += get_n.eq(pick(ndata[f], 0, get_bank))
        with m.Switch(field):
            for f in range(len(SYNAPSE_FIELDS)):
                with m.Case(f):
                    m.d.comb += get_s.eq(pick(sdata[f], 0, get_bank))
        single = (op == Op.SET_N) | (op == Op.SET_S) | (op == Op.INJECT) | \
            (op == Op.CFGR) | (op == Op.CFGW)
        done = Signal()
        m.d.comb += done.eq(
            (in_setup & (single | ((op == Op.CLEAR) & (span_n == 0))))
            | (in_run & Mux(op == Op.CLEAR, last_issue, ~more)))
        with m.Switch(op):
            with m.Case(Op.TICK):
                m.d.comb += p.result.eq(mask_r | cur_mask)
            with m.Case(Op.GET_N):
                m.d.comb += p.result.eq(Mux(get_ok, get_n, 0))
            with m.Case(Op.GET_S):
                m.d.comb += p.result.eq(Mux(get_ok, get_s, 0))
            with m.Case(Op.CFGR):
                m.d.comb += p.result.eq(cfg_value)
        m.d.comb += [
            p.result_valid.eq(done),
            p.result_tag.eq(tag),
            p.result_write.eq((op == Op.TICK) | (op == Op.GET_N) | (op == Op.GET_S)
                              | (op == Op.CFGR)),
        ]

        # ---- control ---------------------------------------------------------------
        with m.Switch(phase):
            with m.Case(Phase.IDLE):
                with m.If(p.valid):
                    m.d.sync += [phase.eq(Phase.SETUP), op.eq(dec_op), field.eq(dec_field),
                                 rs1.eq(p.rs1), rs2.eq(p.rs2), tag.eq(p.tag),
                                 imm.eq(p.insn[20:32]), g.eq(0), i.eq(0)]
            with m.Case(Phase.SETUP):
                with m.If(done):
                    m.d.sync += phase.eq(Phase.IDLE)
                with m.Else():
                    m.d.sync += phase.eq(Phase.RUN)
            with m.Case(Phase.RUN):
                with m.If(done):
                    m.d.sync += phase.eq(Phase.IDLE)
        return m
