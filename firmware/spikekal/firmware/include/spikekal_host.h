/* Host device and counters for C firmware on the Spike-Kal machine (docs/firmware.md):
   console output, exit, the host trace port and 64-bit cycle / instret readers. */
#ifndef SPIKEKAL_HOST_H
#define SPIKEKAL_HOST_H

#include <stdint.h>

#include "spikekal_machine.h"

#define SK_REG8(addr) (*(volatile uint8_t *)(uintptr_t)(addr))
#define SK_REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* Print one character on the host console. */
static inline void sk_putc(char c)
{
    SK_REG8(SK_HOST_CONSOLE) = (uint8_t)c;
}

/* Print a NUL-terminated string (no newline added). */
static inline void sk_puts(const char *s)
{
    while (*s)
        sk_putc(*s++);
}

/* Print an unsigned number in decimal. */
static inline void sk_put_udec(uint32_t value)
{
    char digits[10];
    int n = 0;
    do {
        digits[n++] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value);
    while (n)
        sk_putc(digits[--n]);
}

/* Print a signed number in decimal. */
static inline void sk_put_dec(int32_t value)
{
    if (value < 0) {
        sk_putc('-');
        sk_put_udec(0u - (uint32_t)value);
    } else {
        sk_put_udec((uint32_t)value);
    }
}

/* Print a number as 8 lower-case hex digits. */
static inline void sk_put_hex(uint32_t value)
{
    for (int shift = 28; shift >= 0; shift -= 4)
        sk_putc("0123456789abcdef"[(value >> shift) & 0xfu]);
}

/* End the run with exit code ``code`` (the simulator's exit status). */
static inline __attribute__((noreturn)) void sk_exit(int code)
{
    SK_REG32(SK_HOST_EXIT) = (uint32_t)code;
    for (;;) {
    }
}

/* Append one word to the host-visible trace stream. */
static inline void sk_trace(uint32_t word)
{
    SK_REG32(SK_HOST_TRACE) = word;
}

/* The 64-bit cycle counter, read so that a carry between the halves is not missed. */
static inline uint64_t sk_cycles(void)
{
    uint32_t hi, lo;
    do {
        hi = sk_csr_cycleh();
        lo = sk_csr_cycle();
    } while (hi != sk_csr_cycleh());
    return (uint64_t)hi << 32 | lo;
}

/* The 64-bit count of retired instructions. */
static inline uint64_t sk_instret(void)
{
    uint32_t hi, lo;
    do {
        hi = sk_csr_instreth();
        lo = sk_csr_instret();
    } while (hi != sk_csr_instreth());
    return (uint64_t)hi << 32 | lo;
}

#endif /* SPIKEKAL_HOST_H */
