# Zicsr instructions with CSR names and numbers, and the CSR pseudo-instructions.
    .text
    .globl _start
_start:
    csrrw   a0, mcycle, a1
    csrrs   a2, minstret, a3
    csrrc   a4, mcycleh, a5
    csrrwi  a0, minstreth, 0
    csrrsi  a1, 0xb00, 31
    csrrci  a2, 0x7c0, 17
    csrrs   t0, cycle, zero
    csrrs   t1, 0xc02, x0
    csrr    a0, cycle
    csrr    a1, instret
    csrr    a2, mcycle
    csrr    a3, 0x123
    csrw    mcycle, a0
    csrs    minstret, a1
    csrc    mcycleh, a2
    csrwi   mcycle, 5
    csrsi   minstret, 1
    csrci   mcycle, 31
    rdcycle     s0
    rdcycleh    s1
    rdinstret   s2
    rdinstreth  s3
