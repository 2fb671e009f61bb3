/* Spike-Kal machine memory map (docs/firmware.md): one RAM at 0x8000_0000, 256 KiB,
   holding code, read-only data, data, bss and (at its top) the stack. Sections follow
   each other in that order, each aligned only as its contents require. */
OUTPUT_ARCH(riscv)
ENTRY(_start)

MEMORY
{
    RAM (rwx) : ORIGIN = 0x80000000, LENGTH = 256K
}

/* Code and constants load read/execute, data and bss read/write. */
PHDRS
{
    text PT_LOAD FLAGS(5);
    data PT_LOAD FLAGS(6);
}

SECTIONS
{
    .text : { KEEP(*(.text.start)) *(.text .text.*) } > RAM :text
    .rodata : { *(.rodata .rodata.* .srodata .srodata.*) } > RAM :text
    .data : { *(.data .data.* .sdata .sdata.*) } > RAM :data
    .bss (NOLOAD) : {
        __bss_start = .;
        *(.sbss .sbss.* .bss .bss.* COMMON)
        __bss_end = .;
    } > RAM :data
    __stack_top = ORIGIN(RAM) + LENGTH(RAM);
    /DISCARD/ : { *(.comment) *(.note .note.*) *(.eh_frame .eh_frame_hdr) }
}
