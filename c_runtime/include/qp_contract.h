/* qp_contract.h - the observation/action contract, for C.
 *
 * GENERATED from sim/contract.py by `python -m quadpilot.sim.contract_header`: do not
 * edit; change the contract and regenerate (a test fails while this file is stale).
 * Float constants are the float32 values numpy uses, as exact hexadecimal literals.
 */
#ifndef QP_CONTRACT_H
#define QP_CONTRACT_H

#ifdef __cplusplus
extern "C" {
#endif

/* Dimensions: the thesis's observation, the error integral the "integral" layout
 * appends to it, and the four motor commands. */
#define QP_OBSERVATION_DIM 18
#define QP_INTEGRAL_DIM 3
#define QP_INTEGRAL_OBSERVATION_DIM 21
#define QP_MOTORS 4

/* Offset and size of each field in the observation vector, in contract order. */
#define QP_FIELD_POS_ERROR_OFFSET 0 /* m, world ENU (z up) */
#define QP_FIELD_POS_ERROR_SIZE 3
#define QP_FIELD_ROTATION_OFFSET 3 /* 1, body FLU -> world ENU */
#define QP_FIELD_ROTATION_SIZE 9
#define QP_FIELD_LIN_VEL_OFFSET 12 /* m/s, world ENU */
#define QP_FIELD_LIN_VEL_SIZE 3
#define QP_FIELD_ANG_VEL_OFFSET 15 /* rad/s, world ENU */
#define QP_FIELD_ANG_VEL_SIZE 3
#define QP_FIELD_POS_ERROR_INTEGRAL_OFFSET 18 /* m*s, world ENU (z up) */
#define QP_FIELD_POS_ERROR_INTEGRAL_SIZE 3

#define QP_POSITION_SATURATION_M 0x1.99999ap+1f /* 3.2 m */
#define QP_INTEGRAL_LIMIT_M_S 0x1p-1f /* 0.5 m*s */
#define QP_INTEGRAL_BAND_M 0x1.333334p-2f /* 0.3 m */

#define QP_CONTROL_HZ 20
#define QP_CONTROL_PERIOD_S 0x1.99999ap-5f /* 0.05 s */
#define QP_CONTROL_PERIOD_MS 50U

/* The contract hash of each layout at this rate (the first 16 hex digits of the SHA-256
 * that checkpoints, ONNX metadata and policy.h carry), for compile-time checks. */
#define QP_CONTRACT_HASH_BASE 0x57b8ae7862ba82f5ULL
#define QP_CONTRACT_HASH_INTEGRAL 0xb6cf497b9549a745ULL

#ifdef __cplusplus
}
#endif

#endif /* QP_CONTRACT_H */
