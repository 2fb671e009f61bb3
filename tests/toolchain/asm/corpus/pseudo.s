# The standard pseudo-instructions, li with boundary values included.
    .text
    .globl _start
_start:
    li      a0, 0
    li      a0, 1
    li      a0, -1
    li      a0, 2047
    li      a0, 2048
    li      a0, -2048
    li      a0, -2049
    li      a0, 0x800
    li      a0, 0xfff
    li      a0, 0x1000
    li      a0, 0x1800
    li      a0, 0x12345678
    li      a0, 0xfffff800
    li      a0, 0xfffff7ff
    li      a0, 0x7fffffff
    li      a0, 0x80000000
    li      a0, 0x80000800
    li      a0, 0xffffffff
    li      a0, -2147483648
    li      t0, 0x7ffff800
    li      t1, 0x7ffff7ff
    li      zero, 5
    la      a1, target
    la      a2, datum
    mv      a3, a4
    not     a5, a6
    neg     a7, s0
    nop
    j       target
    jr      t0
    jal     target
    jalr    t1
    call    target
    tail    target
    ret
    beqz    a0, target
    bnez    a1, _start
    blez    a2, target
    bgez    a3, _start
    bltz    a4, target
    bgtz    a5, _start
    bgt     a0, a1, target
    ble     a2, a3, _start
    bgtu    a4, a5, target
    bleu    a6, a7, _start
    seqz    t0, t1
    snez    t2, t3
    sltz    t4, t5
    sgtz    t6, s1
target:
    ret
    .data
datum:
    .word   1
