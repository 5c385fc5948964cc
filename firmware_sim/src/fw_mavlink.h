/* fw_mavlink.h - the generated MAVLink C library, included the same way by every file.
 *
 * The library keeps each channel's state (sequence number, signing) in a static array inside
 * a static inline function, so every translation unit would get its own copy: frames packed
 * in fw_services.c would go out unsigned, with their own sequence numbers. Its documented
 * hook MAVLINK_GET_CHANNEL_STATUS replaces that function with ours (fw_link.c): one state per
 * channel for the whole firmware. The library itself is consumed as mavgen wrote it.
 *
 * Its other hook, HAVE_CRC_ACCUMULATE, replaces the CRC-16/MCRF4XX (X.25) step it computes
 * with shifts (12 instructions a byte on a Cortex-M4) by a 256-entry table lookup (5; the
 * table is 512 B of flash, fw_mavlink_crc.c). Same polynomial, same bits: crc_accumulate is
 * the library's own interface, and tests_c checks the table against the shift form.
 */
#ifndef FW_MAVLINK_H
#define FW_MAVLINK_H

#include <stdint.h>

#define MAVLINK_GET_CHANNEL_STATUS
#include "mavlink_types.h"

/* CRC-16/MCRF4XX of one byte: T[i] is the library's crc_accumulate(i, &0). */
extern const uint16_t fw_mavlink_crc_table[256];
#define HAVE_CRC_ACCUMULATE
static inline void crc_accumulate(uint8_t data, uint16_t *crcAccum)
{
    *crcAccum = (uint16_t)((*crcAccum >> 8) ^ fw_mavlink_crc_table[(*crcAccum ^ data) & 0xFFU]);
}

mavlink_status_t *mavlink_get_channel_status(uint8_t chan);

#include "common/mavlink.h"

#endif /* FW_MAVLINK_H */
