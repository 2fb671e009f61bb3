# Harder cases: ; separators, far branches, %hi/%lo carries, redefined .set, long labels.
    .text
    .globl _start
_start:
    li a0, 1; li a1, 2 ; add a2, a0, a1   # three statements on one line
    li      a3, 0xdeadbeef
    li      a4, -0x12345678
    li      a5, 0x00000fff
    li      a6, 0x7ffff000
    li      a7, -4096
    lui     t0, %hi(far_data)
    addi    t0, t0, %lo(far_data)
    lui     t1, %hi(far_data - 4)
    lw      t2, %lo(far_data - 4)(t1)
10: auipc   t3, %pcrel_hi(far_data)
    lw      t4, %pcrel_lo(10b)(t3)
    la      t5, scratch
    la      t6, far_data + 0x10
    jalr    t0, t1
    jal     t0, near
near:
    beq     a0, a1, far_ahead
    bne     a0, a1, far_back
    call    far_ahead
    tail    far_back
10: j       10f
10: j       10b
far_back:
    .zero   4000
far_ahead:
    .set    STEP, 4
    addi    sp, sp, -STEP
    .set    STEP, 8
    addi    sp, sp, STEP
    sw      zero, STEP - 8(sp)
    ret
    .data
    .space  0x900
far_data:
    .word   far_data, far_data + 4, _start - far_data
    .half   0xffff, -32768
    .balign 4
    .bss
scratch:
    .space  128
