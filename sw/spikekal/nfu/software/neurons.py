"""The neuron subroutines: ``nfu.tick`` (leak, integrate, fire, traces), ``nfu.inject``,
``nfu.clear`` and the field reads and writes."""
from __future__ import annotations

from spikekal.isa.table import NEURON_SCHEMA
from spikekal.nfu.config import MASK_BITS
from spikekal.nfu.registers import (DECAY_SHIFT_MAX)

from spikekal.nfu.software.abi import ROWS
from spikekal.nfu.software.emitter import fits
from spikekal.nfu.software.rules import Rules


class NeuronOps(Rules):
    """Subroutines of the neuron memory."""

    # ---- nfu.tick (reference.tick) ------------------------------------------------------
    def tick_narrow(self) -> bool:
        """Whether every tick intermediate is an int32 (and the fields are in imm12 reach)."""
        (vlo, vhi), (ilo, ihi), (blo, bhi) = (self.range[f] for f in ("v", "i", "bias"))
        slo, shi = ilo + blo, ihi + bhi
        return (self.fields_reachable and fits(vlo - vhi, vhi - vlo) and fits(slo, shi)
                and fits(vlo + slo, vhi + shi))

    def tick_half(self) -> bool:
        """Whether I' + bias + 2^(K_IV-1) stays an int32 (the cheap rshr)."""
        (_, ihi), (_, bhi) = self.range["i"], self.range["bias"]
        return fits(0, ihi + bhi + (1 << (DECAY_SHIFT_MAX - 1)))

    def op_tick(self, key: str) -> None:
        narrow = self.tick_narrow()
        self.function(key, """
            a0 = first neuron, a1 = count -> a0 = spike mask (bit k: neuron a0 + k).
            n = min(count, 32, neurons - a0) neurons, RANGE if fewer than count. Each neuron:
            I' = leak(I, K_I); V' = sat_v(V_REST + leak(V - V_REST, K_V) + rshr(I' + bias, K_IV));
            V' >= V_TH spikes: V' = V_RESET (RESET_MODE 0) or sat_v(V' - (V_TH - V_RESET)) (1),
            tr = sat(leak(tr, K_TR) + A_TR), dec likewise, cnt = sat(cnt + 1); spk = spike.
            Neurons are independent: processed from the last to the first, mask = mask << 1 | s.
            """ + ("Arithmetic: 32-bit." if narrow else
                   "Arithmetic: V' in 64-bit pairs (this configuration's ranges need it)."))
        done = self.fresh("tick_done")
        self.span(MASK_BITS)
        self.ins("mv a5, a2", "a5 = neurons left")
        self.ins("add a6, a0, a2", "a6 = &v[first + n - 1]")
        self.ins("addi a6, a6, -1")
        self.element_pointer("a6", "a6", "v", "t0")
        self.ins("li a0, 0", "mask")
        self.ins(f"beqz a5, {done}")
        loop, fire, nxt = self.fresh("tick_loop"), self.fresh("tick_fire"), self.fresh("tick_next")
        half = None
        if narrow:
            self.ins(f"lw a1, {self.reg('K_I')}(a7)", "loop invariants")
            self.ins(f"lw a2, {self.reg('K_V')}(a7)")
            self.ins(f"lw a3, {self.reg('V_REST')}(a7)")
            self.ins(f"lw a4, {self.reg('K_IV')}(a7)")
            self.ins(f"lw t1, {self.reg('V_TH')}(a7)")
            self.ins(f"lw t2, {self.reg('K_TR')}(a7)")
            self.ins(f"lw t3, {self.reg('K_DEC')}(a7)")
            if self.tick_half():
                half = "t0"
                self.half("t0", "a4")
            self.label(loop)
            self.tick_membrane_narrow(half)
        else:
            self.label(loop)
            self.tick_membrane_wide()
        ad = None if narrow else "a4"
        self.ins("slli a0, a0, 1")
        self.ins(f"bge t4, t1, {fire}", "V' >= V_TH: spike")
        self.ins(f"sw t4, {self.neuron('v', 'a6', 'v', ad)}", "no spike: V = V'")
        self.ins(f"sw zero, {self.neuron('spk', 'a6', 'v', ad)}", "spk = 0")
        self.ins(f"lw t4, {self.neuron('tr', 'a6', 'v', ad)}", "tr = leak(tr, K_TR)")
        self.ins(f"lw t6, {self.neuron('dec', 'a6', 'v', ad)}", "dec = leak(dec, K_DEC)")
        self.leak("t4", "t2", "t5", signed=False)
        self.ins(f"sw t4, {self.neuron('tr', 'a6', 'v', ad)}")
        self.leak("t6", "t3", "t5", signed=False)
        self.ins(f"sw t6, {self.neuron('dec', 'a6', 'v', ad)}")
        self.label(nxt)
        self.ins("addi a6, a6, -4")
        self.ins("addi a5, a5, -1")
        self.ins(f"bnez a5, {loop}")
        self.label(done)
        self.ins("ret")
        self.tick_fire(fire, nxt, ad)

    def tick_membrane_narrow(self, half: str | None) -> None:
        """t4 = V' of the neuron a6 points at, I stored (32-bit; invariants in a1-a4, t0)."""
        self.ins(f"lw t4, {self.neuron('i', 'a6', 'v')}", "I' = leak(I, K_I)")
        self.ins(f"lw t6, {self.neuron('v', 'a6', 'v')}")
        self.leak("t4", "a1", "t5")
        self.ins(f"sw t4, {self.neuron('i', 'a6', 'v')}")
        self.ins(f"lw t5, {self.neuron('bias', 'a6', 'v')}", "r = rshr(I' + bias, K_IV)")
        self.ins("sub t6, t6, a3", "V - V_REST")
        self.ins("add t4, t4, t5")
        self.rshr("t4", "a4", "t5", half)
        self.leak("t6", "a2", "t5")
        self.ins("add t6, t6, a3", "V_REST + leak(V - V_REST, K_V)")
        self.ins("add t4, t4, t6", "V' = sat_v(...)")
        self.sat("t4", "v", "t5")

    def tick_membrane_wide(self) -> None:
        """t4 = V' of the neuron a6 points at, I stored, t1 = V_TH, t2 = K_TR, t3 = K_DEC
        (64-bit pairs; a4 is the far-field address scratch)."""
        ad = "a4"
        self.ins(f"lw t4, {self.neuron('i', 'a6', 'v', ad)}", "I' = leak(I, K_I)")
        self.ins(f"lw t0, {self.reg('K_I')}(a7)")
        self.leak("t4", "t0", "t5")
        self.ins(f"sw t4, {self.neuron('i', 'a6', 'v', ad)}")
        self.ins(f"lw t6, {self.neuron('bias', 'a6', 'v', ad)}", "s = I' + bias (t1, t5)")
        self.pair_sum("t1", "t5", "t4", "t6", "t2")
        self.ins(f"lw t0, {self.reg('K_IV')}(a7)", "r = rshr(s, K_IV)")
        self.pair_rshr("t1", "t5", "t0", "t2", "t3")
        self.ins(f"lw a1, {self.neuron('v', 'a6', 'v', ad)}", "d = V - V_REST (a2, a3)")
        self.ins(f"lw t6, {self.reg('V_REST')}(a7)")
        self.pair_difference("a2", "a3", "a1", "t6", "t2")
        self.ins(f"lw t0, {self.reg('K_V')}(a7)")
        self.pair_leak("a2", "a3", "t0", "t2", "t3", "t4", "a1")
        self.ins("add a2, a2, t6", "V_REST + leak(d, K_V): an int32")
        self.pair_add("t1", "t5", "a2", "t2")
        self.pair_sat("t1", "t5", "v", "t2")
        self.ins("mv t4, t1", "t4 = V'")
        self.ins(f"lw t1, {self.reg('V_TH')}(a7)")
        self.ins(f"lw t2, {self.reg('K_TR')}(a7)")
        self.ins(f"lw t3, {self.reg('K_DEC')}(a7)")

    def tick_fire(self, fire: str, nxt: str, ad: str | None) -> None:
        """The spiking neuron's reset, trace and count increments (t4 = V', t1 = V_TH)."""
        reset, keep = self.fresh("tick_reset"), self.fresh("tick_keep")
        self.label(fire, "spike")
        self.ins("ori a0, a0, 1")
        self.ins("li t5, 1")
        self.ins(f"sw t5, {self.neuron('spk', 'a6', 'v', ad)}", "spk = 1")
        self.ins(f"lw t5, {self.reg('RESET_MODE')}(a7)")
        self.ins(f"lw t6, {self.reg('V_RESET')}(a7)")
        self.ins(f"beqz t5, {reset}", "RESET_MODE 0: V = V_RESET")
        self.ins("sub t4, t4, t1", "1: V_RESET + (V' - V_TH), at most V_MAX:")
        self.ins("li t5, NFU_SOFT_V_MAX", "overshoot and room are unsigned, < 2^v_bits")
        self.ins("sub t5, t5, t6", "room = V_MAX - V_RESET")
        self.ins(f"bleu t4, t5, {keep}")
        self.ins("mv t4, t5")
        self.label(keep)
        self.ins("add t6, t6, t4")
        self.label(reset)
        self.ins(f"sw t6, {self.neuron('v', 'a6', 'v', ad)}")
        for field, k, amp in (("tr", "t2", "A_TR"), ("dec", "t3", "A_DEC")):
            self.ins(f"lw t4, {self.neuron(field, 'a6', 'v', ad)}",
                    f"{field} = sat_{field}(leak({field}) + {amp})")
            self.ins(f"lw t6, {self.reg(amp)}(a7)")
            self.leak("t4", k, "t5", signed=False)
            self.ins("add t4, t4, t6")
            if self.bits[field] == 32:
                ok = self.fresh("nocarry")
                self.ins(f"bgeu t4, t6, {ok}", "a carry saturates")
                self.ins("li t4, -1")
                self.label(ok)
            else:
                self.sat_unsigned("t4", field, "t5")
            self.ins(f"sw t4, {self.neuron(field, 'a6', 'v', ad)}")
        full = self.fresh("cnt_full")
        self.ins(f"lw t4, {self.neuron('cnt', 'a6', 'v', ad)}", "cnt = sat_cnt(cnt + 1)")
        self.ins("li t5, NFU_SOFT_CNT_MAX")
        self.ins(f"beq t4, t5, {full}")
        self.ins("addi t4, t4, 1")
        self.ins(f"sw t4, {self.neuron('cnt', 'a6', 'v', ad)}")
        self.label(full)
        self.ins(f"j {nxt}")

    # ---- nfu.inject, nfu.clear (reference.inject, reference.clear) ---------------------------
    def op_inject(self, key: str) -> None:
        self.function(key, """
            a0 = neuron, a1 = value: bias = sat_bias(rshr(sext(value), IN_SHIFT));
            a neuron beyond memory: RANGE, nothing changes.
            """)
        self.ins("li t0, NFU_SOFT_NEURONS")
        self.ins("bgeu a0, t0, .Lnfu_soft_range")
        self.ins("la t1, nfu_soft_cfg")
        self.ins(f"lw t0, {self.reg('IN_SHIFT')}(t1)")
        self.rshr("a1", "t0", "t2")
        self.sat("a1", "bias", "t2")
        self.element_pointer("t1", "a0", "bias", "t1")
        self.ins("sw a1, 0(t1)")
        self.ins("ret")

    def op_clear(self, key: str) -> None:
        self.function(key, """
            a0 = first neuron, a1 = count: n = min(count, neurons - a0) neurons (RANGE if fewer)
            get V = V_REST and I = tr = dec = spk = cnt = 0; bias is kept.
            """)
        done, loop = self.fresh("clear_done"), self.fresh("clear_loop")
        self.span(None)
        self.ins(f"beqz a2, {done}")
        self.ins(f"lw t1, {self.reg('V_REST')}(a7)")
        self.element_pointer("a3", "a0", "v", "t0")
        self.ins("slli a2, a2, 2")
        self.ins("add a2, a2, a3", "a2 = &v[first + n]")
        self.label(loop)
        self.ins(f"sw t1, {self.neuron('v', 'a3', 'v', 't0')}", "V = V_REST")
        for f in NEURON_SCHEMA:
            if f.name not in ("v", "bias"):
                self.ins(f"sw zero, {self.neuron(f.name, 'a3', 'v', 't0')}", f"{f.name} = 0")
        self.ins("addi a3, a3, 4")
        self.ins(f"bne a3, a2, {loop}")
        self.label(done)
        self.ins("ret")

    # ---- field access (reference.field) ---------------------------------------------------
    def op_get(self, key: str) -> None:
        field = ROWS[key].extra["field"]
        limit = "NFU_SOFT_NEURONS" if ROWS[key].extra["group"] == "neuron" else \
            "NFU_SOFT_SYNAPSES"
        self.function(key, f"a0 = index -> a0 = {field}[a0]; beyond memory: RANGE, a0 = 0.")
        self.ins(f"li t0, {limit}")
        self.ins("bgeu a0, t0, .Lnfu_soft_range_zero")
        self.element_pointer("t0", "a0", field, "t0")
        self.ins("lw a0, 0(t0)")
        self.ins("ret")

    def op_set(self, key: str) -> None:
        field = ROWS[key].extra["field"]
        limit = "NFU_SOFT_NEURONS" if ROWS[key].extra["group"] == "neuron" else \
            "NFU_SOFT_SYNAPSES"
        kind = "sext(value)" if self.signed[field] else "value (unsigned)"
        self.function(key, f"a0 = index, a1 = value: {field}[a0] = sat_{field}({kind}); "
                           f"beyond memory: RANGE, nothing changes.")
        self.ins(f"li t0, {limit}")
        self.ins("bgeu a0, t0, .Lnfu_soft_range")
        if self.signed[field]:
            self.sat("a1", field, "t0")
        else:
            self.sat_unsigned("a1", field, "t0")
        self.element_pointer("t0", "a0", field, "t0")
        self.ins("sw a1, 0(t0)")
        self.ins("ret")

