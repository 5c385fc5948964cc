/* qp_harness_core.h - shared by the bit-exactness harnesses: run the policy over rows of raw
 * float32 observations and pack (int32 status, 4 x float32 pwm) records, little-endian
 * native layout, exactly as export/crosscheck.py writes the expected file. */
#ifndef QP_HARNESS_CORE_H
#define QP_HARNESS_CORE_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "policy.h"

#ifdef __cplusplus
extern "C" {
#endif

#define QP_RECORD_BYTES (sizeof(int32_t) + QP_ACT_DIM * sizeof(float))
#define QP_ROW_BYTES (QP_OBS_DIM * sizeof(float))
#define QP_CHUNK_ROWS 512

static inline void qp_run_rows(const float *obs, size_t rows, unsigned char *out)
{
    size_t i;
    for (i = 0; i < rows; ++i) {
        float pwm[QP_ACT_DIM];
        const int32_t status = (int32_t)quadpilot_policy(obs + i * QP_OBS_DIM, pwm);
        memcpy(out + i * QP_RECORD_BYTES, &status, sizeof status);
        memcpy(out + i * QP_RECORD_BYTES + sizeof status, pwm, sizeof pwm);
    }
}

#ifdef __cplusplus
}
#endif

#endif /* QP_HARNESS_CORE_H */
