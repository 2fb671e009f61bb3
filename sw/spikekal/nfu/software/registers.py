"""The configuration subroutines (``nfu.cfgr``, ``nfu.cfgw``) and the library's data: the
state in RAM at its reset values."""
from __future__ import annotations

from spikekal.isa.table import NEURON_SCHEMA, SYNAPSE_SCHEMA

from spikekal.nfu.software.abi import PREFIX, cfg_words
from spikekal.nfu.software.emitter import KIND_NONE, KIND_RO, KIND_RW, KIND_RW_SIGNED, KIND_W1C
from spikekal.nfu.software.rules import Rules


class RegisterOps(Rules):
    """Configuration register access and the data section."""

    # ---- configuration (reference.cfg_read, reference.cfg_write) ------------------------------
    def op_cfgr(self, key: str) -> None:
        self.function(key, """
            a1 = register index -> a0 = its value; no such register: CFG, a0 = 0.
            """)
        missing = self.fresh("cfgr_missing")
        self.ins("li t0, NFU_SOFT_CFG_WORDS")
        self.ins(f"bgeu a1, t0, {missing}")
        self.ins("la t0, .Lnfu_soft_cfg_kind")
        self.ins("add t0, t0, a1")
        self.ins("lbu t0, 0(t0)")
        self.ins(f"beqz t0, {missing}", "KIND_NONE")
        self.element_pointer("t0", "a1", "cfg", "t0")
        self.ins("lw a0, 0(t0)")
        self.ins("ret")
        self.label(missing)
        self.ins("li a0, 0")
        self.ins("la t0, nfu_soft_cfg")
        self.flag("CFG", "t0", "t1")
        self.ins("ret")

    def op_cfgw(self, key: str) -> None:
        self.function(key, """
            a0 = value, a1 = register index: register = value read with its signedness,
            clamped to its range (CFG if that changed it); STATUS &= ~value (w1c);
            a read-only or missing register: CFG, nothing else changes.
            """)
        refuse, rw, signed, store, done = (self.fresh(s) for s in (
            "cfgw_refuse", "cfgw_rw", "cfgw_signed", "cfgw_store", "cfgw_done"))
        self.ins("la t2, nfu_soft_cfg")
        self.ins("li t0, NFU_SOFT_CFG_WORDS")
        self.ins(f"bgeu a1, t0, {refuse}")
        self.ins("la t0, .Lnfu_soft_cfg_kind")
        self.ins("add t0, t0, a1")
        self.ins("lbu t1, 0(t0)", "t1 = kind")
        self.ins("slli a1, a1, 2")
        self.ins("add t3, t2, a1", "t3 = &cfg[index]")
        self.ins("li t0, NFU_SOFT_KIND_RW")
        self.ins(f"bgeu t1, t0, {rw}")
        self.ins("li t0, NFU_SOFT_KIND_W1C")
        self.ins(f"bne t1, t0, {refuse}", "none or read-only")
        self.ins("lw t0, 0(t2)", "STATUS &= ~value")
        self.ins("not a0, a0")
        self.ins("and t0, t0, a0")
        self.ins("andi t0, t0, NFU_SOFT_STATUS_BITS")
        self.ins("sw t0, 0(t2)")
        self.ins("ret")
        self.label(rw)
        self.ins("la t0, .Lnfu_soft_cfg_lo")
        self.ins("add t0, t0, a1")
        self.ins("lw t4, 0(t0)", "t4 = lo")
        self.ins("la t0, .Lnfu_soft_cfg_hi")
        self.ins("add t0, t0, a1")
        self.ins("lw t5, 0(t0)", "t5 = hi")
        self.ins("mv t6, a0")
        self.ins("li t0, NFU_SOFT_KIND_RW_SIGNED")
        self.ins(f"beq t1, t0, {signed}")
        # unsigned registers all start at 0 in the map: then only their upper bound can bind
        unsigned_lo = any(r.lo for r in self.regs.values() if r.kind == "rw" and not r.signed)
        for label, suffix in ((None, "u"), (signed, "")):
            if label:
                self.label(label)
            up, down = self.fresh("lo"), self.fresh("hi")
            if unsigned_lo or not suffix:
                self.ins(f"bge{suffix} t6, t4, {up}", "clamp" + (" (unsigned)" if suffix else ""))
                self.ins("mv t6, t4")
                self.label(up)
            self.ins(f"ble{suffix} t6, t5, {down}",
                    "clamp (unsigned; lo = 0)" if suffix and not unsigned_lo else "")
            self.ins("mv t6, t5")
            self.label(down)
            if suffix:
                self.ins(f"j {store}")
        self.label(store)
        self.ins("sw t6, 0(t3)")
        self.ins(f"beq t6, a0, {done}", "CFG if clamping changed the value")
        self.label(refuse)
        self.flag("CFG", "t2", "t0")
        self.label(done)
        self.ins("ret")

    # ---- data ---------------------------------------------------------------------------
    def data(self) -> None:
        c = self.c
        words = cfg_words(c)
        kinds, lo, hi, reset = [KIND_NONE] * words, [0] * words, [0] * words, [0] * words
        for index, reg in self.regs.items():
            kinds[index] = {"ro": KIND_RO, "w1c": KIND_W1C}.get(
                reg.kind, KIND_RW_SIGNED if reg.signed else KIND_RW)
            lo[index], hi[index], reset[index] = reg.lo, reg.hi, reg.reset
        names = {i: r.name for i, r in self.regs.items()}
        self.blank()
        self.raw("    .section .rodata")
        self.raw("# per register index: kind, then lo and hi of its range (cfgw clamps to them)")
        self.label(".Lnfu_soft_cfg_kind")
        for start in range(0, words, 16):
            self.ins(".byte " + ", ".join(str(k) for k in kinds[start:start + 16]))
        self.raw("    .balign 4")
        for label, values in ((".Lnfu_soft_cfg_lo", lo), (".Lnfu_soft_cfg_hi", hi)):
            self.label(label)
            for start in range(0, words, 8):
                self.ins(".word " + ", ".join(str(v) for v in values[start:start + 8]))
        self.blank()
        self.raw("    .data")
        self.raw("# the configuration registers by index, at their reset values "
                 "(unmapped indices 0)")
        self.raw("    .balign 4")
        self.raw("    .globl nfu_soft_cfg")
        self.raw("    .type nfu_soft_cfg, @object")
        self.raw(f"    .size nfu_soft_cfg, {4 * words}")
        self.label("nfu_soft_cfg")
        for index in range(words):
            self.ins(f".word {reset[index]}", f"{index} {names.get(index, '-')}")
        self.blank()
        self.raw("    .bss")
        self.raw("# neuron memory: one array per field, in field order, contiguous; "
                 "synapse memory: w, e,")
        self.raw("# synapse index = row * syn_cols + col; all zero at reset")
        self.raw("    .balign 4")
        for f, count in ([(f, c.neurons) for f in NEURON_SCHEMA]
                         + [(f, c.synapses) for f in SYNAPSE_SCHEMA]):
            name = PREFIX + f.name
            self.raw(f"    .globl {name}")
            self.raw(f"    .type {name}, @object")
            self.raw(f"    .size {name}, {4 * count}")
            self.label(name, f.text)
            self.ins(f".zero {4 * count}")


