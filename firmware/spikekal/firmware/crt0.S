/* Start-up code for C firmware on the Spike-Kal machine (docs/firmware.md):
   stack at the top of RAM, .bss cleared, main() called, its return value written
   to the host exit register. Linked first by firmware/spikekal/firmware/link.ld (.text.start). */
#include "spikekal_machine.h"

    .section .text.start, "ax"
    .globl _start
    .type _start, @function
_start:
    la      sp, __stack_top         /* the stack grows down from the end of RAM */
    la      t0, __bss_start
    la      t1, __bss_end
1:  bgeu    t0, t1, 2f              /* byte loop: .bss need not be word aligned */
    sb      zero, 0(t0)
    addi    t0, t0, 1
    j       1b
2:  li      a0, 0                   /* main(0, NULL) */
    li      a1, 0
    call    main
    li      t0, SK_HOST_EXIT
    sw      a0, 0(t0)               /* ends the run with main's return value */
3:  j       3b
    .size _start, . - _start
