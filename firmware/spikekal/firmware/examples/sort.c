/* Sorts 64 pseudo-random words (a 32-bit LCG from a fixed seed) with insertion sort and
   prints them with their sum; exits 0 when the result is ordered. */
#include <stdint.h>

#include "spikekal_host.h"

#define COUNT 64

static int32_t values[COUNT]; /* in .bss: crt0 must clear it */

static uint32_t lcg(uint32_t *state)
{
    *state = *state * 1664525u + 1013904223u; /* Numerical Recipes constants */
    return *state;
}

static void insertion_sort(int32_t *a, int n)
{
    for (int i = 1; i < n; i++) {
        int32_t key = a[i];
        int j = i - 1;
        while (j >= 0 && a[j] > key) {
            a[j + 1] = a[j];
            j--;
        }
        a[j + 1] = key;
    }
}

int main(void)
{
    uint32_t state = 12345u;
    for (int i = 0; i < COUNT; i++)
        values[i] = (int32_t)lcg(&state) >> 8; /* signed, arithmetic shift */
    insertion_sort(values, COUNT);
    int32_t sum = 0;
    int ordered = 1;
    for (int i = 0; i < COUNT; i++) {
        sk_put_dec(values[i]);
        sk_putc(i % 8 == 7 ? '\n' : ' ');
        sum += values[i];
        if (i > 0 && values[i - 1] > values[i])
            ordered = 0;
    }
    sk_puts("sum ");
    sk_put_dec(sum);
    sk_putc('\n');
    return ordered ? 0 : 1;
}
