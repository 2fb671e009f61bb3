"""The rules several subroutines share: a neuron span and a layer descriptor clipped to the
memories (``reference.span``, ``reference.layer``), and their shared tails."""
from __future__ import annotations


from spikekal.nfu.software.emitter import Emitter


class Rules(Emitter):
    """The shared span and layer routines."""

    # ---- shared rules: span and layer (reference.span, reference.layer) ---------------------
    def span(self, limit: int | None) -> None:
        """a2 = n = min(a1, limit, neurons - a0), 0 if a0 >= neurons; RANGE if n < a1.
        a7 = &nfu_soft_cfg; clobbers t0, t1."""
        flagged, clipped = self.fresh("spanok"), self.fresh("clip")
        self.ins("la a7, nfu_soft_cfg")
        self.ins("li a2, 0", "n = 0 when the base is beyond memory")
        self.ins("li t0, NFU_SOFT_NEURONS")
        self.ins(f"bgeu a0, t0, {clipped}")
        self.ins("sub t0, t0, a0", "neurons - base")
        self.ins("mv a2, a1", "n = count")
        if limit is not None:
            self.ins(f"li t1, {limit}")
            skip = self.fresh("limit")
            self.ins(f"bleu a2, t1, {skip}", f"at most {limit}")
            self.ins("mv a2, t1")
            self.label(skip)
        self.ins(f"bleu a2, t0, {clipped}")
        self.ins("mv a2, t0")
        self.label(clipped)
        self.ins(f"beq a2, a1, {flagged}", "RANGE if n < count")
        self.flag("RANGE", "a7", "t0")
        self.label(flagged)

    def layer_routine(self) -> None:
        """The clipped descriptor of layer a0, shared by prop, elig and reward (link t6)."""
        self.raw("# Layer a0's clipped descriptor (reference.layer): a1 = PRE_BASE, "
                 "a2 = pre, a3 = POST_BASE,")
        self.raw("# a4 = post, a5 = W_BASE, a7 = &nfu_soft_cfg; no such layer: LAYER and "
                 "a2 = a4 = 0;")
        self.raw("# RANGE if a count was clipped. Called with jal t6; keeps a0, a6, t4, t5; "
                 "clobbers t0-t3.")
        valid, done, flag = (self.fresh(s) for s in ("valid", "layer", "clipped"))
        self.label(".Lnfu_soft_layer")
        self.ins("la a7, nfu_soft_cfg")
        self.ins("li t0, NFU_SOFT_LAYERS")
        self.ins(f"bltu a0, t0, {valid}")
        self.flag("LAYER", "a7", "t0")
        self.ins("li a2, 0", "an invalid layer processes nothing")
        self.ins("li a4, 0")
        self.ins("jr t6")
        self.label(valid)
        self.ins("slli t0, a0, NFU_SOFT_LAYER_SHIFT")
        self.ins("add t0, t0, a7")
        self.ins("lw a1, NFU_SOFT_L_PRE_BASE(t0)")
        self.ins("lw t1, NFU_SOFT_L_PRE_COUNT(t0)")
        self.ins("lw a3, NFU_SOFT_L_POST_BASE(t0)")
        self.ins("lw t2, NFU_SOFT_L_POST_COUNT(t0)")
        self.ins("lw a5, NFU_SOFT_L_W_BASE(t0)")
        self.ins("li a2, NFU_SOFT_MASK_BITS",
                "pre = max(0, min(PRE_COUNT, 32, neurons - PRE_BASE, syn_rows - W_BASE))")
        self.min_signed("a2", "t1")
        self.ins("li t3, NFU_SOFT_NEURONS")
        self.ins("sub t3, t3, a1")
        self.min_signed("a2", "t3")
        self.ins("li t3, NFU_SOFT_SYN_ROWS")
        self.ins("sub t3, t3, a5")
        self.min_signed("a2", "t3")
        self.max_zero("a2")
        self.ins("li a4, NFU_SOFT_SYN_COLS",
                "post = max(0, min(POST_COUNT, syn_cols, neurons - POST_BASE))")
        self.min_signed("a4", "t2")
        self.ins("li t3, NFU_SOFT_NEURONS")
        self.ins("sub t3, t3, a3")
        self.min_signed("a4", "t3")
        self.max_zero("a4")
        self.ins(f"bne a2, t1, {flag}", "RANGE if either was clipped")
        self.ins(f"beq a4, t2, {done}")
        self.label(flag)
        self.flag("RANGE", "a7", "t0")
        self.label(done)
        self.ins("jr t6")

    def max_zero(self, x: str) -> None:
        done = self.fresh("pos")
        self.ins(f"bgez {x}, {done}", f"{x} = max(0, {x})")
        self.ins(f"li {x}, 0")
        self.label(done)

    def range_tails(self) -> None:
        """Shared ends of the field accesses beyond memory: RANGE, and rd = 0 for a read."""
        self.blank()
        self.label(".Lnfu_soft_range_zero", "index beyond memory: RANGE, rd = 0")
        self.ins("li a0, 0")
        self.label(".Lnfu_soft_range", "index beyond memory: RANGE, nothing changes")
        self.ins("la t0, nfu_soft_cfg")
        self.flag("RANGE", "t0", "t1")
        self.ins("ret")

