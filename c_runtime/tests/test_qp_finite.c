/* test_qp_finite.c - inf and NaN are caught anywhere; extremes and subnormals pass. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[4] = {FLT_MAX, -FLT_MAX, 1e-45f, -0.0f};
    QP_CHECK(qp_all_finite(x, 4) == 1);
    x[2] = (float)INFINITY;
    QP_CHECK(qp_all_finite(x, 4) == 0);
    x[2] = (float)NAN;
    QP_CHECK(qp_all_finite(x, 4) == 0);
    QP_CHECK(qp_all_finite(x, 2) == 1);
    QP_TEST_END("test_qp_finite");
}
