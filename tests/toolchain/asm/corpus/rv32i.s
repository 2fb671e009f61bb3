# Every RV32I base instruction, ABI and xN register names, immediate boundaries.
    .text
    .globl _start
_start:
    lui     a0, 0
    lui     x10, 0xfffff
    lui     t6, 0x80000
    lui     s11, 12345
    auipc   t0, 0
    auipc   x31, 0xfffff
    auipc   gp, 1
    jal     ra, _start
    jal     x0, fwd
    jal     t0, fwd
    jalr    ra, 0(t0)
    jalr    x0, -2048(sp)
    jalr    t1, 2047(s0)
    jalr    a0, a1, 16
    beq     a0, a1, _start
    bne     x1, x2, fwd
    blt     s0, s1, _start
    bge     t3, t4, fwd
    bltu    a6, a7, _start
    bgeu    zero, ra, fwd
    lb      a0, -1(sp)
    lh      a1, 2(fp)
    lw      a2, 2047(x8)
    lbu     a3, -2048(t2)
    lhu     a4, 0(a5)
    lw      a5, (a6)
    sb      a0, 0(sp)
    sh      s2, -4(s3)
    sw      s4, 2047(s5)
    sw      s6, -2048(s7)
fwd:
    addi    a0, a1, 0
    addi    s8, s9, -2048
    addi    s10, s11, 2047
    slti    t3, t4, -1
    sltiu   t5, t6, 2047
    xori    a0, a0, -1
    ori     a1, a1, 0x7f0
    andi    a2, a2, 0xff
    slli    a3, a3, 0
    slli    a4, a4, 31
    srli    a5, a5, 1
    srai    a6, a6, 31
    add     x1, x2, x3
    sub     x4, x5, x6
    sll     x7, x8, x9
    slt     x10, x11, x12
    sltu    x13, x14, x15
    xor     x16, x17, x18
    srl     x19, x20, x21
    sra     x22, x23, x24
    or      x25, x26, x27
    and     x28, x29, x30
    fence
    fence   rw, rw
    fence   iorw, ow
    fence   i, r
    ecall
    ebreak
    add     fp, s0, x0
