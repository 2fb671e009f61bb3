# String directives with the escapes GNU as understands.
    .data
    .globl _start
_start:
    .ascii  "plain"
    .ascii  "a\tb\nc\\d\"e"
    .asciz  "octal \101\102\103 hex \x41\x42"
    .string "", "two", "strings"
    .ascii  "bell\b form\f cr\r"
    .byte   '0', 'z', '\n'
