# The .insn r|i|s|b|u|j forms (standard and custom major opcodes).
    .text
    .globl _start
_start:
    .insn   r 0x33, 0, 0, a0, a1, a2
    .insn   r 0x0b, 7, 0x7f, t0, t1, t2
    .insn   i 0x13, 0, a0, a1, -2048
    .insn   i 0x2b, 4, a3, zero, 17
    .insn   s 0x23, 2, a0, -4(sp)
    .insn   b 0x63, 0, a0, a1, _start
    .insn   u 0x37, a0, 0x12345
    .insn   j 0x6f, ra, _start
