# Every data, section, symbol and alignment directive the assembler accepts.
    .option norvc
    .option norelax
    .option push
    .option pop
    .equ    N, 3
    .set    M, N * 2
    .globl  _start
    .local  helper
    .text
_start:
    la      a0, message
    la      a1, buffer
    .align  4
    addi    a0, a0, N
    .p2align 3
    call    helper
    .balign 16
    nop
helper:
    ret
    .section .rodata
    .balign 4
message:
    .ascii  "abc"
    .asciz  "hello\n"
    .string "tab\there \"quoted\" back\\slash"
    .byte   1, 2, 0xff, -1, 'A'
    .balign 2
    .half   0x1234, -2, M
    .align  2
    .word   0xdeadbeef, -1, M + N, message
    .zero   3
    .space  5
    .p2align 2
    .word   _start
    .data
    .byte   7
    .balign 4
counter:
    .word   0
    .section .data
    .half   1
    .bss
    .balign 4
buffer:
    .zero   64
    .space  16
