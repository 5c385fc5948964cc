/* test_qp_qdense_packed.c - the packed int8 dense kernel of this target (qp_qdense_s8_pk:
 * QP_QPACK 3 SMLAD, 2 SMLAL; none on other targets) against the row-major specification
 * qp_qdense_s8 (+ qp_qlut_s8), bit for bit: random layers and the extremes (every weight and
 * input +-127, biases at the layout's bound) with a table, shifts 33 .. 47; and
 * qp_requant_index against qp_round_shift at every shift. Runs on the host and, built with
 * arm-none-eabi-gcc, under qemu on the Cortex-M4F and M3 (tests/test_qdense_packed.py):
 * its exit status is the verdict, the text is printed on the host only. The int16-input
 * kernel qp_qdense_s16_s8_pk likewise, -128 weights and +-32767 inputs included, on inputs
 * aligned to a word and to a halfword only. */
#include <stdint.h>
#include <string.h>

#include "qp_qkernels.h"
#include "../src/qp_qmath.h"

#if !defined(__arm__)
#include <stdio.h>
#endif

#define MAX_OUT 64

static uint32_t rng = 12345u;
static int failures = 0;

static uint32_t next(void)
{
    rng = rng * 1664525u + 1013904223u;
    return rng >> 8; /* 24 bits */
}


static void check(int ok, int line)
{
    if (!ok) {
        ++failures;
#if !defined(__arm__)
        printf("test_qp_qdense_packed.c:%d: check failed\n", line);
#else
        (void)line;
#endif
    }
}

static void requant_index_every_shift(void)
{
    unsigned t;
    int i;
    for (t = 1; t <= 23; ++t) {
        for (i = 0; i < 400; ++i) {
            int32_t acc = (int32_t)(next() << 8 | (next() & 0xFFu));
            const int32_t mult = (int32_t)((next() << 7 | (next() & 0x7Fu)) & 0x7FFFFFFFu);
            if (i < 4) {
                acc = i == 0 ? INT32_MIN : (i == 1 ? INT32_MAX : (i == 2 ? -1 : 0));
            }
            check(qp_requant_index(acc, mult, t) - 128
                  == (int32_t)qp_round_shift((int64_t)acc * mult, 32u + t), __LINE__);
        }
    }
}

#if QP_QPACK != 0
static int32_t uniform(int32_t lo, int32_t hi) /* [lo, hi], hi - lo < 2^24 */
{
    return lo + (int32_t)(next() % (uint32_t)(hi - lo + 1));
}

static int8_t w[MAX_OUT * QP_QPACK_MAX_IN];
static uint32_t packed[MAX_OUT * QP_QPACK_MAX_IN / 2]; /* int16 pairs: the DSP int16 layer */

/* The DSP kernels round half up (qp_qpack_dsp.h): the export packs a layer for them only
 * where no tie is reachable (qpack.ties_unreachable), which an odd multiplier ensures. */
#if QP_QPACK == 3
#define QP_TIE_FREE 1
#else
#define QP_TIE_FREE 0
#endif

/* The export's layout (export/codegen/qpack.py), written again for the test. */
static void pack(size_t n_in, size_t n_out)
{
    size_t g, i, k;
#if QP_QPACK == 3
    for (g = 0; g < n_out / 4; ++g) {
        for (i = 0; i < n_in / 4; ++i) {
            size_t p, m;
            for (p = 0; p < 2; ++p) {
                const int8_t *lo = w + (4 * g + 2 * p) * n_in, *hi = lo + n_in;
                for (m = 0; m < 2; ++m) {
                    const size_t k0 = 4 * i + m, k1 = k0 + 2;
                    const uint32_t v0 = (uint32_t)(256 * hi[k0] + lo[k0]) & 0xFFFFu;
                    const uint32_t v1 = (uint32_t)(256 * hi[k1] + lo[k1]) & 0xFFFFu;
                    packed[(g * (n_in / 4) + i) * 4 + 2 * p + m] = v0 | v1 << 16;
                }
            }
        }
    }
    (void)k;
#else
    for (g = 0; g < n_out / 4; ++g) {
        for (k = 0; k < n_in; ++k) {
            const int8_t *r = w + 4 * g * n_in + k;
            packed[g * n_in + k] = (uint32_t)(r[0] + 128) | ((uint32_t)r[3 * n_in] & 0xFFu) << 8
                                 | (uint32_t)(r[2 * n_in] + 128) << 16
                                 | ((uint32_t)r[n_in] & 0xFFu) << 24;
        }
    }
    (void)i;
#endif
}

/* A random activation table whose entries for -128 and -127 are equal (as the export's). */
static void random_table(int8_t table[QP_QLUT8_SIZE])
{
    size_t k;
    for (k = 0; k < QP_QLUT8_SIZE; ++k) {
        table[k] = (int8_t)uniform(-127, 127);
    }
    table[0] = table[1];
}

/* The int16-input layout (export/codegen/qpack.py pack_s16), written again for the test. */
static void pack_s16(size_t n_in, size_t n_out)
{
    size_t g, k, at = 0;
    for (g = 0; g < n_out / 4; ++g) {
        const int8_t *r = w + 4 * g * n_in;
#if QP_QPACK == 3
        size_t m;
        for (k = 0; k + 1 < n_in; k += 2) {
            for (m = 0; m < 4; ++m) {
                const int8_t *q = r + m * n_in + k;
                packed[at++] = ((uint32_t)q[0] & 0xFFFFu) | ((uint32_t)q[1] & 0xFFFFu) << 16;
            }
        }
        for (m = 0; (n_in & 1u) != 0u && m < 4; m += 2) {
            const int8_t *q = r + m * n_in + n_in - 1;
            packed[at++] = ((uint32_t)q[0] & 0xFFFFu) | ((uint32_t)q[n_in] & 0xFFFFu) << 16;
        }
#else
        for (k = 0; k < n_in; ++k) {
            packed[at++] = (uint32_t)(uint8_t)r[k] | (uint32_t)(uint8_t)r[n_in + k] << 8
                         | (uint32_t)(uint8_t)r[2 * n_in + k] << 16
                         | (uint32_t)(uint8_t)r[3 * n_in + k] << 24;
        }
#endif
    }
}

/* int16 inputs: kind 0 random (weights -128 .. 127), 1 all +127 and inputs +32767, 2 all
 * -128 and inputs +-32767, 3 weights +-127 alternating by neuron, inputs -32767. */
static void layer_s16(size_t n_in, size_t n_out, int kind)
{
    static int16_t x[QP_QPACK_MAX_IN + 1];
    int8_t y_ref[MAX_OUT], y_pk[MAX_OUT], table[QP_QLUT8_SIZE];
    int32_t bias[MAX_OUT], mult[MAX_OUT];
    const unsigned shift = kind == 0 ? (unsigned)uniform(33, 47) : 36u + (unsigned)kind * 3u;
    const int16_t *xin = x + (kind & 1); /* odd kinds: an input only halfword-aligned */
    size_t j, k;
    for (j = 0; j < n_out; ++j) {
        for (k = 0; k < n_in; ++k) {
            const int8_t s = (int8_t)(kind == 2 ? -128 : (kind == 3 && j % 2 ? -127 : 127));
            w[j * n_in + k] = kind == 0 ? (int8_t)uniform(-128, 127) : s;
        }
        bias[j] = kind == 0 ? uniform(-(1 << 23), 1 << 23) : (j % 2 ? -(1 << 23) : (1 << 23));
        mult[j] = (int32_t)(next() << 6) | (int32_t)(next() & 0x3Fu) | QP_TIE_FREE;
    }
    for (k = 0; k <= n_in; ++k) {
        x[k] = (int16_t)(kind == 0 ? uniform(-QP_Q16_MAX, QP_Q16_MAX)
                                   : (kind == 3 ? -QP_Q16_MAX
                                                : (kind == 2 && k % 2 ? -QP_Q16_MAX : QP_Q16_MAX)));
    }
    random_table(table);
    pack_s16(n_in, n_out);
    qp_qdense_s16_s8(xin, n_in, w, bias, mult, shift, n_out, y_ref);
    qp_qlut_s8(y_ref, y_ref, n_out, table);
    qp_qdense_s16_s8_pk(xin, n_in, packed, bias, mult, shift, n_out, table, y_pk);
    check(memcmp(y_ref, y_pk, n_out) == 0, __LINE__);
}

/* kind: 0 random, 1 all +127, 2 all -127, 3 weights +-127 alternating by neuron */
static void layer(size_t n_in, size_t n_out, int kind)
{
    int8_t x[QP_QPACK_MAX_IN], y_ref[MAX_OUT], y_pk[MAX_OUT], table[QP_QLUT8_SIZE];
    int32_t bias[MAX_OUT], mult[MAX_OUT];
    const unsigned shift = kind == 0 ? (unsigned)uniform(33, 47) : 33u + (unsigned)kind * 4u;
    size_t j, k;
    for (j = 0; j < n_out; ++j) {
        for (k = 0; k < n_in; ++k) {
            const int8_t s = (int8_t)(kind == 2 || (kind == 3 && j % 2) ? -127 : 127);
            w[j * n_in + k] = kind == 0 ? (int8_t)uniform(-127, 127) : s;
        }
        /* |bias| below the DSP layout's bound 2^31 / 256 - n_in 127^2 (>= 2^22) */
        bias[j] = kind == 0 ? uniform(-(1 << 22), 1 << 22) : (j % 2 ? -(1 << 22) : (1 << 22));
        mult[j] = (int32_t)(next() << 6) | (int32_t)(next() & 0x3Fu) | QP_TIE_FREE;
    }
    for (k = 0; k < n_in; ++k) {
        x[k] = (int8_t)(kind == 0 ? uniform(-127, 127) : (kind == 2 ? -127 : 127));
    }
    random_table(table);
    pack(n_in, n_out);
    qp_qdense_s8(x, n_in, w, bias, mult, shift, n_out, y_ref);
    qp_qlut_s8(y_ref, y_ref, n_out, table);
    qp_qdense_s8_pk(x, n_in, packed, bias, mult, shift, n_out, table, y_pk);
    check(memcmp(y_ref, y_pk, n_out) == 0, __LINE__);
}
#endif

int main(void)
{
    requant_index_every_shift();
#if QP_QPACK != 0
    {
        static const size_t ins[] = {4, 8, 12, 20, 64}, outs[] = {4, 8, 64};
        size_t a, b;
        int kind, rep;
        for (a = 0; a < sizeof ins / sizeof ins[0]; ++a) {
            for (b = 0; b < sizeof outs / sizeof outs[0]; ++b) {
                for (kind = 0; kind < 4; ++kind) {
                    for (rep = 0; rep < (kind == 0 ? 20 : 1); ++rep) {
                        layer(ins[a], outs[b], kind);
                        layer_s16(ins[a], outs[b], kind);
                        layer_s16(ins[a] - 1, outs[b], kind);
                        layer_s16(ins[a] - 2, outs[b], kind);
                        layer_s16(ins[a] - 3, outs[b], kind);
                    }
                }
            }
        }
    }
#endif
#if !defined(__arm__)
    printf("test_qp_qdense_packed: %s\n", failures == 0 ? "ok" : "FAILED");
#endif
    return failures == 0 ? 0 : 1;
}
