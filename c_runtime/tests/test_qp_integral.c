/* test_qp_integral.c - the integrator's order of operations, clamping and zero handling. */
#include "qp_observation.h"
#include "qp_test.h"

int main(void)
{
    float integral[3] = {0.0f, 1.99f, -1.99f};
    const float err[3] = {0.1f, 3.2f, -3.2f};
    const float dt = 0.05f;
    const float first = 0.0f + 0.1f * dt; /* the same two roundings as the kernel */
    qp_integrate_error(integral, err, dt);
    QP_CHECK(qp_test_bits(integral[0]) == qp_test_bits(first));
    QP_CHECK(integral[1] == QP_INTEGRAL_LIMIT_M_S && integral[2] == -QP_INTEGRAL_LIMIT_M_S);
    qp_integrate_error(integral, err, dt);
    QP_CHECK(qp_test_bits(integral[0]) == qp_test_bits(first + 0.1f * dt));
    {
        float z[3] = {0.0f, 0.0f, 0.0f};
        const float zero_err[3] = {0.0f, -0.0f, 0.0f};
        qp_integrate_error(z, zero_err, dt);
        QP_CHECK(z[0] == 0.0f && z[1] == 0.0f && z[2] == 0.0f);
    }
    QP_TEST_END("test_qp_integral");
}
