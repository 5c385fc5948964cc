/* test_qp_integral.c - the integrator's order of operations, band, clamping and zero handling. */
#include "qp_observation.h"
#include "qp_test.h"

int main(void)
{
    const float dt = QP_CONTROL_PERIOD_S;
    {
        float integral[3] = {0.0f, 0.499f, -0.499f};
        const float err[3] = {0.1f, QP_INTEGRAL_BAND_M, -QP_INTEGRAL_BAND_M}; /* band edges count */
        const float first = 0.0f + 0.1f * dt; /* the same two roundings as the kernel */
        qp_integrate_error(integral, err, dt);
        QP_CHECK(qp_test_bits(integral[0]) == qp_test_bits(first));
        QP_CHECK(integral[1] == QP_INTEGRAL_LIMIT_M_S && integral[2] == -QP_INTEGRAL_LIMIT_M_S);
        qp_integrate_error(integral, err, dt);
        QP_CHECK(qp_test_bits(integral[0]) == qp_test_bits(first + 0.1f * dt));
    }
    {
        /* Outside the band (either side, or NaN) the integral holds, bit for bit. */
        const uint32_t nan_bits = 0x7fc00000u;
        float nan_err, integral[3] = {0.2f, -0.2f, 0.125f};
        float err[3] = {QP_INTEGRAL_BAND_M, -QP_POSITION_SATURATION_M, 0.0f};
        uint32_t above;
        memcpy(&above, &err[0], sizeof above);
        above += 1u; /* the next float above the (positive) band edge */
        memcpy(&err[0], &above, sizeof above);
        memcpy(&nan_err, &nan_bits, sizeof nan_err);
        err[2] = nan_err;
        qp_integrate_error(integral, err, dt);
        QP_CHECK(integral[0] == 0.2f && integral[1] == -0.2f && integral[2] == 0.125f);
    }
    {
        float z[3] = {0.0f, 0.0f, 0.0f};
        const float zero_err[3] = {0.0f, -0.0f, 0.0f};
        qp_integrate_error(z, zero_err, dt);
        QP_CHECK(z[0] == 0.0f && z[1] == 0.0f && z[2] == 0.0f);
    }
    QP_TEST_END("test_qp_integral");
}
