"""The layer subroutines: ``nfu.prop`` (a spike mask through a layer's weights),
``nfu.elig`` (eligibility from the last tick's spikes) and ``nfu.reward`` (R-STDP)."""
from __future__ import annotations

from spikekal.nfu.config import MASK_BITS
from spikekal.nfu.registers import (SHIFT_MAX)

from spikekal.nfu.software.abi import PREFIX
from spikekal.nfu.software.emitter import fits
from spikekal.nfu.software.rules import Rules


class LayerOps(Rules):
    """Subroutines of the synapse memory, one layer at a time."""

    # ---- nfu.prop (reference.prop) ------------------------------------------------------
    def prop_narrow(self) -> bool:
        """Whether I plus the weights of a whole layer side stays an int32."""
        c = self.c
        pre = min(MASK_BITS, c.neurons, c.syn_rows)
        (ilo, ihi), (wlo, whi) = self.range["i"], self.range["w"]
        return fits(ilo + pre * wlo, ihi + pre * whi)

    def op_prop(self, key: str) -> None:
        narrow = self.prop_narrow()
        self.function(key, """
            a0 = layer, a1 = spike mask. m = mask & (2^pre - 1); each post neuron j:
            I[POST_BASE + j] = sat_i(I + sum of w[W_BASE + i, j] over the set bits i of m),
            summed exactly and saturated once.
            """ + ("The sums fit an int32: rows are added into I, then I is saturated."
                   if narrow else "Sums in 64-bit pairs, one post neuron at a time."))
        done = self.fresh("prop_done")
        self.ins("mv a6, a1", "a6 = mask")
        self.ins("jal t6, .Lnfu_soft_layer")
        self.ins(f"beqz a2, {done}")
        self.ins(f"beqz a4, {done}")
        self.ins("li t0, 32", "m = mask & (2^pre - 1), pre in 1..32")
        self.ins("sub t0, t0, a2")
        self.ins("li t1, -1")
        self.ins("srl t1, t1, t0")
        self.ins("and a6, a6, t1")
        self.ins(f"beqz a6, {done}", "no spike: nothing changes")
        self.array_span("a3", "a4", "a4", "i", "POST_BASE + post")
        self.row_pointer("a5", "w", "t0")
        if narrow:
            self.prop_rows(done)
        else:
            self.prop_columns()
        self.label(done)
        self.ins("ret")

    def prop_rows(self, done: str) -> None:
        bit, row, nxt, sat = (self.fresh(s) for s in ("prop_bit", "prop_row", "prop_next",
                                                      "prop_sat"))
        self.label(bit, "for each pre neuron i (mask bit 0 = row a5)")
        self.ins("andi t0, a6, 1")
        self.ins(f"beqz t0, {nxt}")
        self.ins("mv t1, a3")
        self.ins("mv t2, a5")
        self.label(row, "I[POST_BASE + j] += w[row, j] (exact: the sums fit)")
        self.ins("lw t4, 0(t2)")
        self.ins("lw t3, 0(t1)")
        self.ins("addi t2, t2, 4")
        self.ins("add t3, t3, t4")
        self.ins("sw t3, 0(t1)")
        self.ins("addi t1, t1, 4")
        self.ins(f"bne t1, a4, {row}")
        self.label(nxt)
        self.ins("srli a6, a6, 1")
        self.ins("addi a5, a5, NFU_SOFT_ROW_BYTES")
        self.ins(f"bnez a6, {bit}")
        self.label(sat, "then saturate each post current once")
        self.ins("lw t3, 0(a3)")
        self.sat("t3", "i", "t4")
        self.ins("sw t3, 0(a3)")
        self.ins("addi a3, a3, 4")
        self.ins(f"bne a3, a4, {sat}")

    def prop_columns(self) -> None:
        col, bit, skip = self.fresh("prop_col"), self.fresh("prop_bit"), self.fresh("prop_skip")
        self.label(col, "for each post neuron j: acc = I (t3, t4)")
        self.ins("lw t3, 0(a3)")
        self.ins("srai t4, t3, 31")
        self.ins("mv t5, a6", "mask bits left")
        self.ins("mv a0, a5", "&w[W_BASE][j]")
        self.label(bit)
        self.ins("andi a7, t5, 1")
        self.ins(f"beqz a7, {skip}")
        self.ins("lw a7, 0(a0)")
        self.pair_add("t3", "t4", "a7", "a1")
        self.label(skip)
        self.ins("srli t5, t5, 1")
        self.ins("addi a0, a0, NFU_SOFT_ROW_BYTES")
        self.ins(f"bnez t5, {bit}")
        self.pair_sat("t3", "t4", "i", "a1")
        self.ins("sw t3, 0(a3)")
        self.ins("addi a3, a3, 4")
        self.ins("addi a5, a5, 4")
        self.ins(f"bne a3, a4, {col}")

    # ---- nfu.elig (reference.elig) ------------------------------------------------------
    def elig_bounds(self) -> tuple[int, tuple[int, int]]:
        """The largest STDP term, and the range of e before its saturation."""
        (_, ahi), (_, thi) = self.c.unsigned_range(self.c.amp_bits), self.range["tr"]
        (elo, ehi) = self.range["e"]
        term = ahi * thi
        return term, (elo - term, ehi + term)

    def op_elig(self, key: str) -> None:
        term, (lo, hi) = self.elig_bounds()
        narrow = fits(lo, hi)
        half = narrow and fits(0, term + (1 << (SHIFT_MAX - 1)))
        self.function(key, """
            a0 = layer. For every pre i < pre, post j < post, with e = e[W_BASE + i, j]:
            e = sat_e(leak(e, K_E)
                 + spk[POST_BASE + j] * rshr(A_PLUS * tr[PRE_BASE + i], E_SHIFT)
                 - spk[PRE_BASE + i] * rshr(A_MINUS * tr[POST_BASE + j], E_SHIFT)).
            A row whose pre neuron did not spike takes the loop without the depression term.
            """ + ("Arithmetic: 32-bit." if narrow else
                   "Arithmetic: 64-bit pairs (this configuration's ranges need it)."))
        done = self.fresh("elig_done")
        self.ins("jal t6, .Lnfu_soft_layer")
        self.ins(f"beqz a2, {done}")
        self.ins(f"beqz a4, {done}")
        self.array_span("a1", "a2", "a2", "tr", "PRE_BASE + pre")
        self.array_span("a3", "a4", "a4", "tr", "POST_BASE + post")
        self.row_pointer("a5", "e", "t0")
        if narrow:
            self.elig_narrow(half)
        else:
            self.elig_wide()
        self.label(done)
        self.ins("ret")

    def elig_rows(self, pot, synapse) -> None:
        """The loops of nfu.elig: ``pot()`` computes a row's potentiation term, then one of
        two inner loops (without and with the depression term) runs ``synapse(with_dep)``
        on every synapse of the row (a5 = &e, t4 = &tr of the post neuron)."""
        row, plain, dep, end = (self.fresh(s) for s in ("elig_row", "elig_pot", "elig_dep",
                                                        "elig_row_end"))
        self.label(row, "for each pre neuron (a1 = &tr[PRE_BASE + i])")
        pot()
        self.ins(f"lw t5, {self.neuron('spk', 'a1', 'tr', 't5')}", "pre spiked?")
        self.ins("mv t4, a3", "t4 = &tr[POST_BASE + j]")
        self.ins(f"bnez t5, {dep}")
        for label, with_dep in ((plain, False), (dep, True)):
            self.label(label, "for each post neuron" + (" (pre spiked)" if with_dep else ""))
            synapse(with_dep)
            self.ins("addi t4, t4, 4")
            self.ins("addi a5, a5, 4")
            self.ins(f"bne t4, a4, {label}")
            if not with_dep:
                self.ins(f"j {end}")
        self.label(end)
        self.ins("sub t5, a4, a3", "a5 = next synapse row")
        self.ins("sub a5, a5, t5")
        self.ins("addi a5, a5, NFU_SOFT_ROW_BYTES")
        self.ins("addi a1, a1, 4")
        self.ins(f"bne a1, a2, {row}")

    def elig_narrow(self, half: bool) -> None:
        """32-bit: K_E in a6, A_PLUS in a0, A_MINUS in t0, E_SHIFT in a7 (its half in t1)."""
        self.ins(f"lw a6, {self.reg('K_E')}(a7)", "loop invariants")
        self.ins(f"lw a0, {self.reg('A_PLUS')}(a7)")
        self.ins(f"lw t0, {self.reg('A_MINUS')}(a7)")
        self.ins(f"lw a7, {self.reg('E_SHIFT')}(a7)")
        h = None
        if half:
            h = "t1"
            self.half("t1", "a7")

        def pot():
            self.ins("lw t2, 0(a1)", "pot = rshr(A_PLUS * tr_pre, E_SHIFT)")
            self.ins("mul t2, t2, a0")
            self.rshr("t2", "a7", "t5", h)

        def synapse(with_dep):
            skip = self.fresh("elig_nopot")
            self.ins("lw t3, 0(a5)", "e = leak(e, K_E)")
            self.ins(f"lw t6, {self.neuron('spk', 't4', 'tr', 't6')}")
            self.leak("t3", "a6", "t5")
            self.ins(f"beqz t6, {skip}", "post spiked: + pot")
            self.ins("add t3, t3, t2")
            self.label(skip)
            if with_dep:
                self.ins("lw t5, 0(t4)", "- rshr(A_MINUS * tr_post, E_SHIFT)")
                self.ins("mul t5, t5, t0")
                self.rshr("t5", "a7", "t6", h)
                self.ins("sub t3, t3, t5")
            self.sat("t3", "e", "t5")
            self.ins("sw t3, 0(a5)")

        self.elig_rows(pot, synapse)

    def elig_wide(self) -> None:
        """64-bit pairs: pot in (a0, a6), dep in (t0, t1), e in (t2, t3); registers reloaded."""
        def pot():
            self.ins("lw t5, 0(a1)", "pot = rshr(A_PLUS * tr_pre, E_SHIFT) (a0, a6)")
            self.ins(f"lw t6, {self.reg('A_PLUS')}(a7)")
            self.ins("mul a0, t5, t6")
            self.ins("mulhu a6, t5, t6")
            self.ins(f"lw t5, {self.reg('E_SHIFT')}(a7)")
            self.pair_rshr("a0", "a6", "t5", "t6", "t2")

        def synapse(with_dep):
            skip = self.fresh("elig_nopot")
            if with_dep:
                self.ins("lw t5, 0(t4)", "dep = rshr(A_MINUS * tr_post, E_SHIFT) (t0, t1)")
                self.ins(f"lw t6, {self.reg('A_MINUS')}(a7)")
                self.ins("mul t0, t5, t6")
                self.ins("mulhu t1, t5, t6")
                self.ins(f"lw t5, {self.reg('E_SHIFT')}(a7)")
                self.pair_rshr("t0", "t1", "t5", "t6", "t2")
            self.ins("lw t2, 0(a5)", "e = leak(e, K_E) (t2, t3)")
            self.ins(f"lw t5, {self.reg('K_E')}(a7)")
            self.leak("t2", "t5", "t6")
            self.ins("srai t3, t2, 31")
            self.ins(f"lw t5, {self.neuron('spk', 't4', 'tr', 't5')}")
            self.ins(f"beqz t5, {skip}", "post spiked: + pot")
            self.pair_add_pair("t2", "t3", "a0", "a6", "t5")
            self.label(skip)
            if with_dep:
                self.pair_sub_pair("t2", "t3", "t0", "t1", "t5")
            self.pair_sat("t2", "t3", "e", "t5")
            self.ins("sw t2, 0(a5)")

        self.elig_rows(pot, synapse)

    # ---- nfu.reward (reference.reward) ----------------------------------------------------
    def reward_bounds(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """The range of R * e, and of w + rshr(R * e, LR_SHIFT) before the clamp."""
        rlo, rhi = self.c.signed_range(self.c.reward_bits)
        elo, ehi = self.range["e"]
        corners = [rlo * elo, rlo * ehi, rhi * elo, rhi * ehi]
        plo, phi = min(corners), max(corners)
        wlo, whi = self.range["w"]
        return (plo, phi), (wlo + plo, whi + phi)

    def op_reward(self, key: str) -> None:
        (plo, phi), (lo, hi) = self.reward_bounds()
        narrow = fits(plo, phi) and fits(lo, hi)
        self.function(key, """
            a0 = layer | j << 8, a1 = R. On post neuron j of layer a0 & 0xFF (RANGE if j >= post
            of a valid layer): R = clamp(sext(a1), REWARD_MIN, REWARD_MAX) and for every pre i,
            w[W_BASE + i, j] = min(max(w + rshr(R * e, LR_SHIFT), W_MIN), W_MAX).
            """ + ("Arithmetic: 32-bit." if narrow else
                   "Arithmetic: 64-bit pairs (this configuration's ranges need it)."))
        done, ok = self.fresh("reward_done"), self.fresh("reward_ok")
        self.ins("mv a6, a1", "a6 = R")
        self.ins("srli t4, a0, 8", "t4 = j")
        self.ins("andi a0, a0, 0xFF", "a0 = layer")
        self.ins("jal t6, .Lnfu_soft_layer")
        self.ins("li t0, NFU_SOFT_LAYERS")
        self.ins(f"bgeu a0, t0, {done}", "no such layer: LAYER only")
        self.ins(f"bltu t4, a4, {ok}")
        self.flag("RANGE", "a7", "t0")
        self.ins("ret")
        self.label(ok)
        self.ins(f"beqz a2, {done}")
        self.sat("a6", "reward", "t0", self.c.reward_bits)
        self.ins("slli a5, a5, NFU_SOFT_ROW_SHIFT", "a5 = &w[W_BASE][j], a3 = &e[W_BASE][j]")
        self.ins("slli t4, t4, 2")
        self.ins("add a5, a5, t4")
        self.ins(f"la t0, {PREFIX}e")
        self.ins("add a3, a5, t0")
        self.ins(f"la t0, {PREFIX}w")
        self.ins("add a5, a5, t0")
        self.ins("slli a2, a2, NFU_SOFT_ROW_SHIFT")
        self.ins("add a2, a2, a5", "a2 = &w[W_BASE + pre][j]")
        self.ins(f"lw t0, {self.reg('LR_SHIFT')}(a7)")
        self.ins(f"lw t2, {self.reg('W_MIN')}(a7)")
        self.ins(f"lw t3, {self.reg('W_MAX')}(a7)")
        loop = self.fresh("reward_row")
        if narrow:
            h = None
            if fits(plo, phi + (1 << (SHIFT_MAX - 1))):
                h = "t1"
                self.half("t1", "t0")
            self.label(loop, "for each pre row")
            self.ins("lw t4, 0(a3)")
            self.ins("lw t5, 0(a5)")
            self.ins("mul t4, t4, a6", "R * e")
            self.rshr("t4", "t0", "t6", h)
            self.ins("add t5, t5, t4")
            self.clamp_runtime("t5", "t2", "t3")
            self.ins("sw t5, 0(a5)")
        else:
            self.label(loop, "for each pre row")
            self.ins("lw t4, 0(a3)")
            self.ins("mul a0, t4, a6", "R * e (a0, a1)")
            self.ins("mulh a1, t4, a6")
            self.pair_rshr("a0", "a1", "t0", "t4", "t5")
            self.ins("lw t5, 0(a5)")
            self.pair_add("a0", "a1", "t5", "t4")
            store, wide = self.fresh("reward_store"), self.fresh("reward_wide")
            self.ins("srai t4, a0, 31")
            self.ins(f"bne t4, a1, {wide}", "beyond int32")
            self.clamp_runtime("a0", "t2", "t3")
            self.ins(f"j {store}")
            self.label(wide)
            self.ins("mv a0, t3", "above: W_MAX")
            self.ins(f"bgez a1, {store}")
            self.ins("mv a0, t2", "below: min(W_MIN, W_MAX)")
            self.min_signed("a0", "t3")
            self.label(store)
            self.ins("sw a0, 0(a5)")
        self.ins("addi a3, a3, NFU_SOFT_ROW_BYTES")
        self.ins("addi a5, a5, NFU_SOFT_ROW_BYTES")
        self.ins(f"bne a5, a2, {loop}")
        self.label(done)
        self.ins("ret")

    def clamp_runtime(self, x: str, lo: str, hi: str) -> None:
        """x = min(max(x, lo), hi) (so hi wins when lo > hi)."""
        above = self.fresh("max")
        self.ins(f"bge {x}, {lo}, {above}", f"{x} = min(max({x}, W_MIN), W_MAX)")
        self.ins(f"mv {x}, {lo}")
        self.label(above)
        self.min_signed(x, hi)

