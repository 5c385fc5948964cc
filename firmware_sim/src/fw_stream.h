/* fw_stream.h - MAVLink 2 over a byte stream (a UART): framing, resynchronisation, pairing.
 *
 * A serial link has no datagram boundaries, so the unit the UDP build relies on is gone: bytes
 * go through the generated parser (mavlink_frame_char_buffer), and
 *   - resynchronisation: when the parser rejects a frame (bad CRC, bad signature, an unknown
 *     message, a length that ran into the next frame after a truncation), the bytes after that
 *     frame's start marker are parsed again, so a valid frame hidden inside a rejected one is
 *     still found; bytes outside any frame are junk, counted and skipped;
 *   - pairing: the simulator sends the target of a step immediately before its state. A state
 *     is acted on only with the target frame that came right before it, with no rejected frame
 *     or junk byte in between; a state without one is dropped (dropped_unpaired), and one
 *     whose target was refused too (dropped_target_rejected), so a state can never fly to a
 *     stale target. Any junk or rejected frame cancels a pending target.
 *
 * Payload runs: in its payload state (MAVLINK_PARSE_STATE_GOT_MSGID3) the generated parser only
 * stores the byte at packet_idx, adds it to the checksum and moves to GOT_PAYLOAD after the
 * len-th; it checks nothing else. fw_stream does exactly that for all the payload bytes at
 * hand in one loop (8 instructions a byte instead of about 70 through the parser and its
 * call), leaving the parser's state as byte-by-byte parsing would (tests_c compares the two
 * after every batch). Everything that decides something (start, length, flags, message id,
 * CRC_EXTRA, checksum, signature) still goes through the parser a byte at a time.
 */
#ifndef FW_STREAM_H
#define FW_STREAM_H

#include <stddef.h>
#include <stdint.h>

#include "fw_link.h"

/* Room for a partial frame (at most MAVLINK_MAX_PACKET_LEN - 1 bytes stay after each batch)
 * and a batch: the buffer is compacted only when a batch would not fit behind what stays. */
#define FW_STREAM_MAX_BATCH (MAVLINK_MAX_PACKET_LEN + 1U)
#define FW_STREAM_BUF_LEN (2U * MAVLINK_MAX_PACKET_LEN)

typedef struct {
    mavlink_status_t status;
    mavlink_message_t work; /* the frame being parsed; whole when fw_link_parse_char ends it */
    /* buf[start, len): bytes from the start marker of the frame being parsed on; those before
     * pos are parsed. */
    uint8_t buf[FW_STREAM_BUF_LEN];
    size_t start, pos, len;
    float pending[3];
    fw_pairing pairing; /* the frame right before: a valid target, a rejected one, or none */
} fw_stream;

void fw_stream_init(fw_stream *s, fw_link *l);
/* Received bytes, copied in: n bytes received together at now_us (one clock reading and one
 * receive note for the batch, not per byte: the per-step cost), parsed in order: the header,
 * checksum and signature bytes of each frame one at a time by the generated parser, its
 * payload as one run (above). */
void fw_stream_feed(fw_stream *s, fw_link *l, const uint8_t *bytes, size_t n, uint64_t now_us);
/* The same without the copy, for a transport that writes the bytes in place: where up to n
 * (<= FW_STREAM_MAX_BATCH) bytes may be written, then how many were, parsed as above. */
uint8_t *fw_stream_space(fw_stream *s, size_t n);
void fw_stream_take(fw_stream *s, fw_link *l, size_t n, uint64_t now_us);

#endif /* FW_STREAM_H */
