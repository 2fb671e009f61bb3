# %hi/%lo/%pcrel_hi/%pcrel_lo, numeric local labels and constant expressions.
    .equ    BASE, 0x10000000
    .equ    WORDS, 4
    .set    BYTES, WORDS * 4
    .text
    .globl _start
_start:
    lui     a0, %hi(table)
    addi    a0, a0, %lo(table)
    lui     a1, %hi(table + 8)
    lw      a2, %lo(table + 8)(a1)
    sw      a2, %lo(table + 8)(a1)
1:  auipc   a3, %pcrel_hi(table)
    addi    a3, a3, %pcrel_lo(1b)
2:  auipc   a4, %pcrel_hi(table + 12)
    lw      a5, %pcrel_lo(2b)(a4)
    sw      a5, %pcrel_lo(2b)(a4)
    lui     t0, %hi(BASE)
    sb      a0, %lo(BASE)(t0)
    li      t1, BYTES
    li      t2, (1 << 10) | 3
    li      t3, -5 + 2 * 3
    li      t4, ~0x0f
    li      t5, (BASE >> 16) - 1
    addi    s0, s0, BYTES / 2 - 1
    andi    s1, s1, 0xff & ~3
    slli    s2, s2, WORDS + 1
1:  addi    a0, a0, -1
    bnez    a0, 1b
    beqz    a1, 1f
    j       1b
1:  bnez    a1, 1b
    j       3f
3:  j       1b
end:
    .data
    .balign 4
table:
    .word   1, 2, 3, 4
    .word   table, end - _start, BASE + 4, -WORDS
