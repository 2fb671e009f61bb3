/* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320) of the standard check string and
   of a buffer filled at run time, with a table built at run time; exits 0 when the check
   value is the published 0xcbf43926. */
#include <stdint.h>

#include "spikekal_host.h"

static uint32_t table[256];
static uint8_t buffer[1000];

static void make_table(void)
{
    for (uint32_t n = 0; n < 256; n++) {
        uint32_t c = n;
        for (int k = 0; k < 8; k++)
            c = c & 1u ? 0xedb88320u ^ (c >> 1) : c >> 1;
        table[n] = c;
    }
}

static uint32_t crc32(const uint8_t *data, uint32_t length)
{
    uint32_t c = 0xffffffffu;
    for (uint32_t i = 0; i < length; i++)
        c = table[(c ^ data[i]) & 0xffu] ^ (c >> 8);
    return c ^ 0xffffffffu;
}

int main(void)
{
    static const char check[] = "123456789";
    make_table();
    uint32_t check_crc = crc32((const uint8_t *)check, sizeof check - 1);
    for (uint32_t i = 0; i < sizeof buffer; i++)
        buffer[i] = (uint8_t)(i * 7u + (i >> 3));
    uint32_t buffer_crc = crc32(buffer, sizeof buffer);
    sk_puts("crc32(\"123456789\") = ");
    sk_put_hex(check_crc);
    sk_puts("\ncrc32(buffer) = ");
    sk_put_hex(buffer_crc);
    sk_putc('\n');
    return check_crc == 0xcbf43926u ? 0 : 1;
}
