/* qp_binary.c - elementwise Add/Sub/Mul/Div with scalar broadcasting.
 *
 * The switch is outside the loops so each loop is branch-free and vectorisable. */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_binary(qp_binop op, const float *a, size_t a_step, const float *b, size_t b_step,
               float *y, size_t n)
{
    size_t i;
    switch (op) {
    case QP_ADD:
        for (i = 0; i < n; ++i) {
            y[i] = a[i * a_step] + b[i * b_step];
        }
        break;
    case QP_SUB:
        for (i = 0; i < n; ++i) {
            y[i] = a[i * a_step] - b[i * b_step];
        }
        break;
    case QP_MUL:
        for (i = 0; i < n; ++i) {
            y[i] = a[i * a_step] * b[i * b_step];
        }
        break;
    case QP_DIV:
        for (i = 0; i < n; ++i) {
            y[i] = a[i * a_step] / b[i * b_step];
        }
        break;
    }
}
