"""The NFU's per-lane datapaths, pipelined: the LIF tick, the propagation sum, the STDP
eligibility update and the reward update (docs/hardware.md, "Pipeline").

A step's memory data arrive in stage 1 (the cycle after its reads were issued); each
stage is at most one carry chain (after a shift, a rotation between banks or a DSP
multiply) and ends in registers; the last stage of an operation (``WRITE_STAGE``)
computes the values its memory write takes. Each builder returns a record of the
values later logic needs; the registers of one datapath in one lane are the fields of
one struct signal (``Registers``: pysim updates one signal per clock edge, not one per
register), loaded only while the unit runs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from amaranth import Array, Const, Module, Mux, Shape, Signal, Value, signed, unsigned
from amaranth.lib import data

from spikekal.hw.nfu.arith import leak, leak_borrow, minus, round_bit, saturate, saturate_fits
from spikekal.nfu.config import BIAS, CNT, DEC, SPK, TR, I, NFUConfig, V

# the stage in which each operation writes its results (stage 1: its data arrive)
WRITE_STAGE = {"tick": 5, "prop": 2, "elig": 4, "reward": 4}
STAGES = max(WRITE_STAGE.values())


def wire(module, expr, name):
    """A signal driven (comb, in ``module``) by ``expr``: the lane datapaths live in their own
    small modules so that pysim re-evaluates each only when its own inputs change."""
    sig = Signal(Value.cast(expr).shape(), name=name)
    module.d.comb += sig.eq(expr)
    return sig


def fit(expr, shape):
    """``expr`` truncated to ``shape``, for a value known to lie in its range (a leak never
    grows a magnitude, a value between two in-range values is in range)."""
    shape = Shape.cast(shape)
    bits = Value.cast(expr)[:shape.width]
    return bits.as_signed() if shape.signed else bits


class Registers:
    """Pipeline registers that are fields of one struct signal ``name``.

    ``add(name, expr)`` returns the register's output (a wire driven from its field);
    ``build(m, comb, enable)`` makes the signal, loads every field from its expression
    when ``enable`` (in ``m``'s sync domain) and drives the outputs in ``comb``."""

    def __init__(self, name: str):
        self.name = name
        self.fields: dict[str, tuple[Signal, Value]] = {}

    def add(self, name: str, expr) -> Signal:
        out = Signal(Value.cast(expr).shape(), name=f"{self.name}_{name}")
        self.fields[name] = (out, Value.cast(expr))
        return out

    def build(self, m: Module, comb: Module, enable) -> Signal:
        layout = data.StructLayout({n: out.shape() for n, (out, _) in self.fields.items()})
        reg = Signal(layout, name=self.name)
        comb.d.comb += [out.eq(reg[n]) for n, (out, _) in self.fields.items()]
        with m.If(enable):
            m.d.sync += [reg[n].eq(expr) for n, (_, expr) in self.fields.items()]
        return reg


@dataclass
class Config:
    """The configuration registers a datapath reads: a signal, or an ``int`` for a register
    fixed at elaboration; ``derived`` are registered functions of them (``derived``)."""

    values: dict
    derived: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.values[name]


def derived(m: Module, c: NFUConfig, cfg: Config, enable) -> dict:
    """Functions of the configuration registers the datapaths need, registered (loaded when
    ``enable``, in SETUP: a configuration write takes effect from the next operation,
    whose SETUP loads them): the reset step V_TH - V_RESET, whether V_TH is V's minimum,
    whether W_MIN > W_MAX."""
    v_lo = c.signed_range(c.v_bits)[0]
    values = {"step": cfg["V_TH"] - cfg["V_RESET"], "th_is_lo": cfg["V_TH"] == v_lo,
              "w_inverted": cfg["W_MIN"] > cfg["W_MAX"]}
    out = {}
    for name, expr in values.items():
        expr = Value.cast(expr)
        if isinstance(expr, Const):
            out[name] = expr
            continue
        out[name] = reg = Signal(expr.shape(), name=f"cfg_{name}")
        with m.If(enable):
            m.d.sync += reg.eq(expr)
    return out


def pick(values, b, rot, lanes):
    """values[(b + rot) % L]: the value, among per-bank values, that bank b needs."""
    if lanes == 1:
        return values[0]
    return Array(values)[(b + rot)[:(lanes - 1).bit_length()]]


# ---- tick ----------------------------------------------------------------------------------

@dataclass
class TickLane:
    """One lane's tick: the fields it writes (stage 5) and its spike (stage 4)."""

    fields: dict
    fired: Value


def tick_lane(regs: Registers, comb: Module, row: list, b: int, cfg: Config,
              c: NFUConfig) -> TickLane:
    """The LIF tick of the neuron row ``row`` (fields by index, from bank b's memory):

    stage 1: V - V_REST, the leaks of I, tr and dec;
    stage 2: V_REST + leak(V - V_REST) as V - ((V - V_REST) >> K_V) - borrow, I' + bias;
    stage 3: the membrane sum u = that + rshr(I' + bias, K_IV);
    stage 4: u >= V_TH, u < V_min; min(max(u, V_min), V_max) - (V_TH - V_RESET); the spike;
             the traces and count to write: tr and dec plus their spike increments and
             cnt + 1 (each saturating), formed beside the spike decision and chosen by it,
             so only the unchanged fields ride the pipeline;
    stage 5: V (kept, reset to V_RESET, or reduced by subtraction and saturated).
    """
    shapes = [Shape.cast(s) for s in (signed(c.v_bits), signed(c.i_bits),
                                      unsigned(c.trace_bits), unsigned(c.dec_bits))]
    v_shape, i_shape, tr_shape, dec_shape = shapes
    cnt_shape = unsigned(c.cnt_bits)
    d = cfg.derived

    def w(expr, name):
        return wire(comb, expr, f"tick{b}_{name}")

    v, cur, tr, dc, bias, cnt = (row[f] for f in (V, I, TR, DEC, BIAS, CNT))
    s1 = {n: regs.add(f"s1_{n}", e) for n, e in {
        "v": v, "vd": w(v - cfg["V_REST"], "vd"),
        "i": w(fit(leak(cur, cfg["K_I"]), i_shape), "i1"),
        "tr": w(fit(leak(tr, cfg["K_TR"]), tr_shape), "tr1"),
        "dec": w(fit(leak(dc, cfg["K_DEC"]), dec_shape), "dec1"),
        "cnt": cnt, "bias": bias}.items()}
    vd = s1["vd"]
    s2 = {n: regs.add(f"s2_{n}", e) for n, e in {
        "t": w(fit(minus(s1["v"], vd >> cfg["K_V"], leak_borrow(vd, cfg["K_V"])), v_shape),
               "t"),
        "sum": w(s1["i"] + s1["bias"], "sum"),
        **{k: s1[k] for k in ("i", "tr", "dec", "cnt")}}.items()}
    total = s2["sum"]
    s3 = {n: regs.add(f"s3_{n}", e) for n, e in {
        "u": w(s2["t"] + (total >> cfg["K_IV"]) + round_bit(total, cfg["K_IV"]), "u"),
        **{k: s2[k] for k in ("i", "tr", "dec", "cnt")}}.items()}
    u = s3["u"]
    bounded, fits = saturate_fits(u, v_shape)         # min(max(u, V_min), V_max)
    bounded = w(bounded, "bounded")
    below = ~fits & u[-1]
    fired = w((u >= cfg["V_TH"]) | (below & d["th_is_lo"]), "fired")
    tr_up = w(saturate(s3["tr"] + cfg["A_TR"], tr_shape), "tr_up")
    dec_up = w(saturate(s3["dec"] + cfg["A_DEC"], dec_shape), "dec_up")
    cnt_up = w(fit(s3["cnt"] + ~s3["cnt"].all(), cnt_shape), "cnt_up")     # saturating
    s4 = {n: regs.add(f"s4_{n}", e) for n, e in {
        "fired": fired, "v": bounded, "sub": w(bounded - d["step"], "sub"), "i": s3["i"],
        "tr": w(Mux(fired, tr_up, s3["tr"]), "tr_out"),
        "dec": w(Mux(fired, dec_up, s3["dec"]), "dec_out"),
        "cnt": w(Mux(fired, cnt_up, s3["cnt"]), "cnt_out")}.items()}
    # not fired: u < V_TH <= V_max, so the bounded u is max(u, V_min), what golden keeps
    reset = Mux(cfg["RESET_MODE"], saturate(s4["sub"], v_shape), cfg["V_RESET"])
    fields = {V: w(Mux(s4["fired"], reset, s4["v"]), "v_out"), I: s4["i"], TR: s4["tr"],
              DEC: s4["dec"], SPK: s4["fired"], CNT: s4["cnt"]}
    return TickLane(fields, fired)


# ---- prop ----------------------------------------------------------------------------------

def prop_lane(comb: Module, acc: Signal, current, weight, first, b: int, c: NFUConfig):
    """The propagation sum of one post neuron: stage 1 adds the step's weight to its current
    (the group's first spike) or to the running sum; stage 2 saturates the sum to I (what
    the group's last spike writes). Returns (the next sum, the value to write)."""
    total = wire(comb, fit(Mux(first, current, acc) + weight, acc.shape()), f"sum{b}")
    return total, wire(comb, saturate(acc, signed(c.i_bits)), f"i_new{b}")


def prop_accumulator(c: NFUConfig, b: int) -> Signal:
    """A lane's running sum: wide enough for I plus 32 weights (``max(i, w + 6) + 2`` bits)."""
    return Signal(signed(max(c.i_bits, c.w_bits + 6) + 2), name=f"acc{b}")


# ---- elig ----------------------------------------------------------------------------------

@dataclass
class EligShared:
    """The pre neuron's terms, the same for every lane: A_PLUS * tr_pre (stage 1 register)
    and its spike flag in stages 1 and 2."""

    potentiation: Signal
    spike_s1: Signal
    spike_s2: Signal


def elig_shared(regs: Registers, comb: Module, tr_pre, spk_pre, cfg: Config) -> EligShared:
    pot = regs.add("pot", wire(comb, cfg["A_PLUS"] * tr_pre, "pot"))
    spike1 = regs.add("spk_pre1", spk_pre)
    spike2 = regs.add("spk_pre2", spike1)
    return EligShared(pot, spike1, spike2)


def elig_lane(regs: Registers, comb: Module, e_old, tr_post, spk_post, shared: EligShared,
              b: int, cfg: Config, c: NFUConfig) -> Value:
    """The STDP update of one synapse, sat(leak(e, K_E) + spk_post rshr(A_PLUS tr_pre,
    E_SHIFT) - spk_pre rshr(A_MINUS tr_post, E_SHIFT)): stage 1 the leak and the
    depression product; stage 2 adds the potentiation, stage 3 subtracts the depression
    (each term's rounding bit a carry), stage 4 saturates. Returns the value to write."""
    es = cfg["E_SHIFT"]

    def w(expr, name):
        return wire(comb, expr, f"elig{b}_{name}")

    e1 = regs.add("e", w(fit(leak(e_old, cfg["K_E"]), signed(c.e_bits)), "e1"))
    dep = regs.add("dep", w(cfg["A_MINUS"] * tr_post, "dep"))
    post1 = regs.add("spk_post", spk_post)
    pot = shared.potentiation
    x = regs.add("x", w(e1 + Mux(post1, pot >> es, 0) + (post1 & round_bit(pot, es)), "x"))
    dep2 = regs.add("dep2", dep)
    pre2 = shared.spike_s2
    y = regs.add("y", w(minus(x, Mux(pre2, dep2 >> es, 0), pre2 & round_bit(dep2, es)), "y"))
    return w(saturate(y, signed(c.e_bits)), "e_new")


# ---- reward --------------------------------------------------------------------------------

def reward_lane(regs: Registers, comb: Module, w_old, e_old, reward, b: int, cfg: Config,
                c: NFUConfig) -> Value:
    """w = min(max(w + rshr(R e, LR_SHIFT), W_MIN), W_MAX): stage 1 registers the memory's
    w and e (a block RAM's output goes to a register, not into a multiplier), stage 2 the
    product R e, stage 3 the rounded sum (saturated to one bit beyond w, which keeps the
    clamp's result), stage 4 the clamp. Returns the value to write."""
    lr = cfg["LR_SHIFT"]

    def w(expr, name):
        return wire(comb, expr, f"reward{b}_{name}")

    e1 = regs.add("e_read", e_old)
    w1 = regs.add("w_read", w_old)
    product = regs.add("product", w(reward * e1, "product"))
    weight = regs.add("w", w1)
    total = regs.add("t", w(saturate(weight + (product >> lr) + round_bit(product, lr),
                                     signed(c.w_bits + 1)), "t"))
    w_min, w_max = cfg["W_MIN"], cfg["W_MAX"]
    high = (total > w_max) | cfg.derived["w_inverted"]
    return w(Mux(high, w_max, Mux(total < w_min, w_min, fit(total, signed(c.w_bits)))),
             "w_new")
