/* fw_stream.c - byte-stream MAVLink input for the firmware (see fw_stream.h). */
#include "fw_stream.h"

#include <string.h>

void fw_stream_init(fw_stream *s, fw_link *l)
{
    memset(s, 0, sizeof(*s));
    fw_link_rx_status_init(l, &s->status);
}

static int parser_idle(const fw_stream *s)
{
    return s->status.parse_state == MAVLINK_PARSE_STATE_UNINIT ||
           s->status.parse_state == MAVLINK_PARSE_STATE_IDLE;
}

static void drop_pending(fw_stream *s, fw_link *l)
{
    if (s->pairing == FW_PAIR_TARGET) {
        fw_core_count(&l->core, FWC_TARGETS_DROPPED);
    }
    s->pairing = FW_PAIR_NONE;
}

/* Moves the live bytes, buf[start, len), to the front (a forward copy: the source is above the
 * destination). */
static void compact(fw_stream *s)
{
    size_t i;
    for (i = s->start; i < s->len; i++) {
        s->buf[i - s->start] = s->buf[i];
    }
    s->len -= s->start;
    s->pos -= s->start;
    s->start = 0;
}

/* Drops the frame begun at start by its start marker only: what follows is parsed again. */
static void rescan_after_start(fw_stream *s)
{
    s->start++;
    s->pos = s->start;
}

/* The payload bytes at hand, as the generated parser's GOT_MSGID3 state takes them one by one
 * (fw_stream.h): stored, added to the checksum, GOT_PAYLOAD after the last. */
static void payload_run(fw_stream *s)
{
    mavlink_message_t *m = &s->work;
    uint8_t *dst = (uint8_t *)_MAV_PAYLOAD_NON_CONST(m) + s->status.packet_idx;
    const uint8_t *src = s->buf + s->pos, *end;
    size_t k = (size_t)(m->len - s->status.packet_idx); /* >= 1 in this state */
    uint16_t crc = m->checksum;
    if (k > s->len - s->pos) {
        k = s->len - s->pos; /* >= 1: run() calls this only with bytes left */
    }
    end = src + k;
    do {
        crc_accumulate(*src, &crc);
        *dst++ = *src++;
    } while (src != end);
    m->checksum = crc;
    s->status.packet_idx = (uint8_t)(s->status.packet_idx + k);
    s->pos += k;
    if (s->status.packet_idx == m->len) {
        s->status.parse_state = MAVLINK_PARSE_STATE_GOT_PAYLOAD;
    }
}

static void on_frame(fw_stream *s, fw_link *l, uint64_t now_us)
{
    const mavlink_message_t *m = &s->work;
    if (m->msgid == MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED) {
        drop_pending(s, l); /* two targets in a row: only the latest travels with a state */
        s->pairing = fw_link_decode_target(l, m, s->pending) == 0 ? FW_PAIR_TARGET
                                                                  : FW_PAIR_REJECTED;
    } else if (m->msgid == MAVLINK_MSG_ID_ODOMETRY) {
        if (s->pairing == FW_PAIR_NONE) {
            fw_core_count(&l->core, FWC_DROP_UNPAIRED);
        } else {
            fw_link_on_paired_state(l, m, s->pairing, s->pending, now_us);
        }
        s->pairing = FW_PAIR_NONE;
    } else {
        drop_pending(s, l); /* anything between a target and its state breaks the pair */
        fw_link_on_other_frame(l, FW_LINK_SIM, m, now_us);
    }
}

/* Parses the buffered bytes from pos on. A rejected frame is dropped by its start marker only
 * and everything after it is parsed again, from a fresh parser state. */
static void run(fw_stream *s, fw_link *l, uint64_t now_us)
{
    while (s->pos < s->len) {
        uint8_t c, r;
        if (s->status.parse_state == MAVLINK_PARSE_STATE_GOT_MSGID3) {
            payload_run(s);
            continue;
        }
        c = s->buf[s->pos++];
        if (parser_idle(s) && c != MAVLINK_STX) {
            /* Between frames: junk, or a MAVLink 1 frame (ODOMETRY does not exist in v1). */
            if (c == MAVLINK_STX_MAVLINK1) {
                fw_link_on_mavlink1(l, FW_LINK_SIM, now_us);
            } else {
                fw_core_count(&l->core, FWC_JUNK_BYTES);
            }
            drop_pending(s, l);
            s->start = s->pos;
            continue;
        }
        r = fw_link_parse_char(&s->work, &s->status, c); /* the frame stays in work */
        if (r == MAVLINK_FRAMING_INCOMPLETE) {
            if (parser_idle(s)) { /* the generated parser gave up early (bad length or flags) */
                fw_core_count(&l->core, FWC_MALFORMED);
                drop_pending(s, l);
                rescan_after_start(s);
            }
            continue;
        }
        if (r == MAVLINK_FRAMING_OK) {
            s->start = s->pos;
            on_frame(s, l, now_us);
            continue;
        }
        drop_pending(s, l);
        if (fw_link_on_rejected(l, r, &s->work)) {
            s->start = s->pos; /* another dialect's whole frame: skipped by its length */
            continue;
        }
        fw_link_rx_status_init(l, &s->status);
        rescan_after_start(s);
    }
}

/* Each batch is parsed before the next is written: what stays buffered is at most a partial
 * frame (fewer than MAVLINK_MAX_PACKET_LEN bytes), so after compact() a batch always fits. */
uint8_t *fw_stream_space(fw_stream *s, size_t n)
{
    if (s->start == s->len) { /* nothing kept (the usual case between steps): no copy */
        s->start = s->pos = s->len = 0;
    } else if (n > sizeof(s->buf) - s->len) {
        compact(s);
    }
    return s->buf + s->len;
}

void fw_stream_take(fw_stream *s, fw_link *l, size_t n, uint64_t now_us)
{
    if (n == 0U) {
        return;
    }
    fw_core_note_rx(&l->core, now_us); /* bytes from the simulator: not idle */
    s->len += n;
    run(s, l, now_us);
}

void fw_stream_feed(fw_stream *s, fw_link *l, const uint8_t *bytes, size_t n, uint64_t now_us)
{
    while (n > 0U) {
        size_t k = n < FW_STREAM_MAX_BATCH ? n : FW_STREAM_MAX_BATCH;
        memcpy(fw_stream_space(s, k), bytes, k);
        fw_stream_take(s, l, k, now_us);
        bytes += k;
        n -= k;
    }
}
