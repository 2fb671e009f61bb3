/* Fixed-point (Q16.16) matrix code: C = A * B for 4x4 matrices and y = C * x, products
   rounded to nearest (ties up) with 64-bit intermediates; prints C, y and the trace. */
#include <stdint.h>

#include "spikekal_host.h"

#define N 4
#define FRAC 16

typedef int32_t q16;

static q16 qmul(q16 a, q16 b)
{
    int64_t p = (int64_t)a * b;
    return (q16)((p + (1 << (FRAC - 1))) >> FRAC);
}

static void matmul(q16 c[N][N], q16 a[N][N], q16 b[N][N])
{
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++) {
            q16 sum = 0;
            for (int k = 0; k < N; k++)
                sum += qmul(a[i][k], b[k][j]);
            c[i][j] = sum;
        }
}

static q16 a[N][N], b[N][N], c[N][N];
static q16 x[N], y[N];

int main(void)
{
    /* Entries computed at run time: a[i][j] = (i - 2j) + (i*j)/8, b[i][j] = 1.5 - (i + j)/3. */
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            a[i][j] = (i - 2 * j) * (1 << FRAC) + (i * j) * (1 << (FRAC - 3));
            b[i][j] = 3 * (1 << (FRAC - 1)) - (i + j) * (1 << FRAC) / 3;
        }
        x[i] = (i + 1) * (1 << FRAC) / 7;
    }
    matmul(c, a, b);
    q16 trace = 0;
    for (int i = 0; i < N; i++) {
        y[i] = 0;
        for (int k = 0; k < N; k++)
            y[i] += qmul(c[i][k], x[k]);
        trace += c[i][i];
        for (int j = 0; j < N; j++) {
            sk_put_dec(c[i][j]);
            sk_putc(j == N - 1 ? '\n' : ' ');
        }
    }
    sk_puts("y");
    for (int i = 0; i < N; i++) {
        sk_putc(' ');
        sk_put_dec(y[i]);
    }
    sk_puts("\ntrace ");
    sk_put_dec(trace);
    sk_putc('\n');
    return 0;
}
