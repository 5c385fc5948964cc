/* qp_qdense.c - int8-weight dense layers with int32 sums, for int8 and int16 activations.
 * Every partial sum is bounded by |bias| + sum |w| * QMAX, which the generator checks is at
 * most INT32_MAX for each neuron: no signed overflow. */
#include "qp_qkernels.h"

#define QP_QDENSE(name, act_t, qmax)                                                     \
    void name(const act_t *x, size_t n_in, const int8_t *w, const int32_t *bias,          \
              const int32_t *mult, unsigned shift, size_t n_out, act_t *y)               \
    {                                                                                     \
        size_t j, k;                                                                      \
        for (j = 0; j < n_out; ++j) {                                                     \
            const int8_t *row = w + j * n_in;                                             \
            int32_t acc = bias[j];                                                        \
            for (k = 0; k < n_in; ++k) {                                                  \
                acc += (int32_t)row[k] * (int32_t)x[k];                                   \
            }                                                                             \
            y[j] = (act_t)qp_requant(acc, mult[j], shift, (qmax));                        \
        }                                                                                 \
    }

QP_QDENSE(qp_qdense_s8, int8_t, QP_Q8_MAX)
QP_QDENSE(qp_qdense_s16, int16_t, QP_Q16_MAX)
