/* fw_mavlink.h - the generated MAVLink C library, included the same way by every file.
 *
 * The library keeps each channel's state (sequence number, signing) in a static array inside
 * a static inline function, so every translation unit would get its own copy: frames packed
 * in fw_services.c would go out unsigned, with their own sequence numbers. Its documented
 * hook MAVLINK_GET_CHANNEL_STATUS replaces that function with ours (fw_link.c): one state per
 * channel for the whole firmware. The library itself is consumed as mavgen wrote it.
 */
#ifndef FW_MAVLINK_H
#define FW_MAVLINK_H

#include <stdint.h>

#define MAVLINK_GET_CHANNEL_STATUS
#include "mavlink_types.h"

mavlink_status_t *mavlink_get_channel_status(uint8_t chan);

#include "common/mavlink.h"

#endif /* FW_MAVLINK_H */
