/* fw_params.h - the parameter table behind the MAVLink parameter protocol (fw_services.c).
 *
 * Every parameter is a float (MAV_PARAM_TYPE_REAL32) holding an integer, so the C-cast and the
 * byte-wise encodings agree and every client reads the same number. A set is range-checked;
 * read-only parameters and flight-affecting ones while a flight is in progress are refused,
 * and the refusal is answered with the current value (fw_services.c). Nothing is persisted:
 * the command line (or the PIL configuration block) gives the start values, so a restarted
 * firmware flies exactly as configured (README "Parameters").
 */
#ifndef FW_PARAMS_H
#define FW_PARAMS_H

#include <stdint.h>

#include "fw_core.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FW_PARAM_ID_LEN 16 /* MAVLink param_id: 16 characters, NUL-padded when shorter */

typedef enum {
    FWP_FS_TIMEOUT_MS = 0, /* failsafe after this long without a valid state */
    FWP_SYSID,             /* our MAVLink system id (read-only: --sysid) */
    FWP_STATUS_MS,         /* SYS_STATUS interval, 0 = off */
    FWP_COUNTERS_MS,       /* NAMED_VALUE_INT counters burst interval, 0 = off */
    FWP_IDLE_MS,           /* no simulator datagram for this long: idle rates */
    FWP_HASH_0,            /* the policy's contract hash, 16 bits each, HASH_3 the top ones */
    FWP_HASH_1,
    FWP_HASH_2,
    FWP_HASH_3,
    FWP_COUNT
} fw_param;

typedef enum {
    FW_PARAM_OK = 0,
    FW_PARAM_READ_ONLY,
    FW_PARAM_OUT_OF_RANGE, /* outside [min, max], not an integer, or not finite */
    FW_PARAM_IN_FLIGHT     /* changes the failsafe of a flight in progress */
} fw_param_result;

/* The index of the parameter named id (16 bytes, NUL-padded), or -1. */
int fw_param_find(const char id[FW_PARAM_ID_LEN]);
/* Its name into id (16 bytes, NUL-padded as on the wire). */
void fw_param_name(int index, char id[FW_PARAM_ID_LEN]);
float fw_param_get(const fw_core *c, uint8_t sysid, int index);
fw_param_result fw_param_set(fw_core *c, int index, float value);

#ifdef __cplusplus
}
#endif

#endif /* FW_PARAMS_H */
