/* Drives two LIF neurons through the NFU macros and checks every result against values
   worked out by hand (default NFUConfig: 24-bit V; docs/isa.md for the rules). Prints
   one line per check and exits with the number of failed checks. */
#include <stdint.h>

#include "spikekal_host.h"
#include "spikekal_nfu.h"

enum { CFG_K_V = 8, CFG_K_I = 9, CFG_K_IV = 10, CFG_V_TH = 16 };

static int failures;

static void check(const char *what, uint32_t got, uint32_t want)
{
    sk_puts(what);
    sk_puts(" = ");
    sk_put_dec((int32_t)got);
    if (got != want) {
        sk_puts(" (expected ");
        sk_put_dec((int32_t)want);
        sk_putc(')');
        failures++;
    }
    sk_putc('\n');
}

int main(void)
{
    NFU_CFGW(100, CFG_V_TH);   /* spike when V >= 100 */
    NFU_CFGW(1, CFG_K_V);      /* V leaks by half of (V - V_REST) per tick, rounded */
    NFU_CFGW(0, CFG_K_I);
    NFU_CFGW(0, CFG_K_IV);     /* V gains I + bias unscaled */
    check("cfgr V_TH", NFU_CFGR(CFG_V_TH), 100);

    /* Saturation: V is 24 bits, so 0x7fffffff becomes 2^23 - 1. */
    NFU_SET_V(0, 0x7fffffff);
    check("saturated V", NFU_GET_V(0), 8388607);
    NFU_CLEAR(0, 2);
    check("cleared V", NFU_GET_V(0), 0);

    NFU_SET_BIAS(0, 60);       /* neuron 0: V = 60, 90, 105 -> spike */
    NFU_SET_BIAS(1, 200);      /* neuron 1: spikes every tick */
    check("tick 1 mask", NFU_TICK(0, 2), 2);
    check("V0 after tick 1", NFU_GET_V(0), 60);
    check("tick 2 mask", NFU_TICK(0, 2), 2);
    check("V0 after tick 2", NFU_GET_V(0), 90);   /* 60 - 30 + 60 */
    check("tick 3 mask", NFU_TICK(0, 2), 3);      /* 90 - 45 + 60 = 105 >= 100 */
    check("V0 after spike", NFU_GET_V(0), 0);     /* V_RESET */
    check("count 0", NFU_GET_CNT(0), 1);
    check("count 1", NFU_GET_CNT(1), 3);
    check("spike flag 0", NFU_GET_SPK(0), 1);
    check("status", NFU_CFGR(0), 0);
    return failures;
}
