/* qp_integral.c - one step of the position-error integrator of the "integral" layout. */
#include "qp_numerics.h"
#include "qp_observation.h"

void qp_integrate_error(float integral[QP_INTEGRAL_DIM], const float pos_error[QP_INTEGRAL_DIM],
                        float dt)
{
    int i;
    for (i = 0; i < QP_INTEGRAL_DIM; ++i) {
        const float e = pos_error[i];
        /* Two comparisons, not fabsf: no libm, and a NaN error is outside the band. */
        const float step = (e >= -QP_INTEGRAL_BAND_M && e <= QP_INTEGRAL_BAND_M) ? e * dt : 0.0f;
        const float sum = integral[i] + step;
        /* Clamp as the numpy reference does (np.clip): the limit itself when beyond it. */
        integral[i] = sum < -QP_INTEGRAL_LIMIT_M_S ? -QP_INTEGRAL_LIMIT_M_S
                      : (sum > QP_INTEGRAL_LIMIT_M_S ? QP_INTEGRAL_LIMIT_M_S : sum);
    }
}
