/* fw_link.c - decode datagrams into fw_core calls, encode fw_core results (see fw_link.h). */
#include "fw_link.h"

#include <string.h>

#include "fw_services.h"

/* Seconds from the Unix epoch to 2015-01-01, the MAVLink signing epoch. */
#define FW_SIGNING_EPOCH_S 1420070400ULL

#define FW_ARMED_MODE (MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_HIL_ENABLED | \
                       MAV_MODE_FLAG_GUIDED_ENABLED)
#define FW_SAFE_MODE (MAV_MODE_FLAG_HIL_ENABLED)
#define FW_HIL_FLAG_LOCKSTEP 1ULL /* HIL_ACTUATOR_CONTROLS.flags bit 0: lockstep simulation */

/* Bits 0..2 of type_mask ignore x, y, z: a target must carry a position. */
#define FW_TYPEMASK_IGNORE_POSITION 0x7U

/* n / d for d < 2^16, by long division in 16-bit digits: on the Cortex-M4 image a plain
 * 64-bit division links libgcc's __udivmoddi4 (750 bytes) for these two uses. */
static uint64_t div_u64_small(uint64_t n, uint32_t d)
{
    uint64_t q = 0;
    uint32_t r = 0;
    int i;
    for (i = 3; i >= 0; i--) {
        uint32_t cur = (r << 16) | (uint32_t)((n >> (16 * i)) & 0xFFFFU); /* < d * 2^16 */
        q |= (uint64_t)(cur / d) << (16 * i);
        r = cur % d;
    }
    return q;
}

/* The one channel-state table (fw_mavlink.h says why it is not the library's own). */
mavlink_status_t *mavlink_get_channel_status(uint8_t chan)
{
    static mavlink_status_t status[MAVLINK_COMM_NUM_BUFFERS];
    return &status[chan];
}

uint32_t fw_link_boot_ms(const fw_link *l, uint64_t now_us)
{
    return (uint32_t)div_u64_small(now_us - l->core.boot_us, 1000U);
}

void fw_link_init(fw_link *l, const fw_args *args, uint64_t now_us, uint64_t unix_us,
                  fw_send_fn send, void *send_ctx)
{
    mavlink_status_t *tx[FW_LINKS];
    int i;
    tx[0] = mavlink_get_channel_status(FW_LINK_SIM);
    tx[1] = mavlink_get_channel_status(FW_LINK_GCS);
    memset(l, 0, sizeof(*l));
    fw_core_init(&l->core, args->failsafe_ms, now_us);
    l->sysid = args->sysid;
    l->send = send;
    l->send_ctx = send_ctx;
    l->signing_on = args->signing;
    for (i = 0; i < FW_LINKS; i++) {
        tx[i]->signing = NULL;
        tx[i]->signing_streams = NULL;
    }
    if (args->signing) {
        memcpy(l->signing.secret_key, args->signing_key, sizeof(l->signing.secret_key));
        l->signing.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
        l->signing.link_id = 0;
        /* Starting from the wall clock keeps our timestamps above those a previous run of this
         * firmware used, so a restarted firmware is not taken for a replay by its peer. */
        l->signing.timestamp = unix_us > FW_SIGNING_EPOCH_S * 1000000ULL
                                   ? div_u64_small(unix_us - FW_SIGNING_EPOCH_S * 1000000ULL, 10U)
                                   : 0ULL;
        l->signing.accept_unsigned_callback = NULL; /* nothing unsigned is accepted */
        for (i = 0; i < FW_LINKS; i++) { /* one key and one timestamp for both links */
            tx[i]->signing = &l->signing;
            tx[i]->signing_streams = &l->streams;
        }
    }
}

void fw_link_send(fw_link *l, fw_link_id to, const mavlink_message_t *msg)
{
    uint16_t n = mavlink_msg_to_send_buffer(l->tx, msg);
    l->send(l->send_ctx, to, l->tx, n);
}

void fw_link_add_busy(fw_link *l, uint64_t us)
{
    l->core.busy_us += us;
}

static void send_controls(fw_link *l, const fw_reply *r)
{
    float controls[16];
    int i;
    memset(controls, 0, sizeof(controls));
    for (i = 0; i < FW_MOTORS; i++) {
        controls[i] = r->pwm[i]; /* PWM percent, the policy's float bits unchanged */
    }
    mavlink_msg_hil_actuator_controls_pack_chan(l->sysid, FW_COMPID, FW_LINK_SIM, &l->txmsg,
                                                r->time_usec, controls,
                                                (uint8_t)(r->armed ? FW_ARMED_MODE : FW_SAFE_MODE),
                                                FW_HIL_FLAG_LOCKSTEP);
    fw_link_send(l, FW_LINK_SIM, &l->txmsg);
}

static void send_safe_output(fw_link *l)
{
    fw_reply r;
    int i;
    r.time_usec = 0U; /* answers no state: a lockstep simulator never takes it for a reply */
    r.armed = 0;
    for (i = 0; i < FW_MOTORS; i++) {
        r.pwm[i] = FW_SAFE_PWM;
    }
    send_controls(l, &r);
}

void fw_link_statustext(fw_link *l, fw_link_id to, uint8_t severity, const char *text)
{
    char buf[MAVLINK_MSG_STATUSTEXT_FIELD_TEXT_LEN];
    memset(buf, 0, sizeof(buf));
    strncpy(buf, text, sizeof(buf) - 1U);
    mavlink_msg_statustext_pack_chan(l->sysid, FW_COMPID, to, &l->txmsg, severity, buf, 0U, 0U);
    fw_link_send(l, to, &l->txmsg);
}

/* STATUSTEXT to both links (the ground station sees failsafe entry and exit too). */
static void send_statustext(fw_link *l, uint8_t severity, const char *text)
{
    fw_link_statustext(l, FW_LINK_SIM, severity, text);
    fw_link_statustext(l, FW_LINK_GCS, severity, text);
}

/* One NAMED_VALUE_INT frame into buf; returns its length. */
static size_t pack_named_int(fw_link *l, const char *name, uint32_t v, uint64_t now_us,
                             uint8_t *buf)
{
    char field[MAVLINK_MSG_NAMED_VALUE_INT_FIELD_NAME_LEN];
    size_t len = strlen(name);
    uint32_t boot_ms = fw_link_boot_ms(l, now_us);
    memset(field, 0, sizeof(field));
    /* MAVLink names are 10 chars without a NUL when full; ours are at most 10. */
    memcpy(field, name, len < sizeof(field) ? len : sizeof(field));
    mavlink_msg_named_value_int_pack_chan(l->sysid, FW_COMPID, FW_LINK_SIM, &l->txmsg, boot_ms,
                                          field, (int32_t)(v > INT32_MAX ? INT32_MAX : v));
    return mavlink_msg_to_send_buffer(buf, &l->txmsg);
}

/* All counters as NAMED_VALUE_INT frames in one datagram, once a second. */
static void send_counters(fw_link *l, uint64_t now_us)
{
    size_t n = 0;
    const char *name = fw_counter_short_names;
    int i;
    for (i = 0; i < FWC_COUNT; i++, name += strlen(name) + 1U) {
        n += pack_named_int(l, name, l->core.counters[i], now_us, l->tx + n);
    }
    l->send(l->send_ctx, FW_LINK_SIM, l->tx, n);
}

void fw_link_send_named_int(fw_link *l, const char *name, uint32_t value, uint64_t now_us)
{
    size_t n = pack_named_int(l, name, value, now_us, l->tx);
    l->send(l->send_ctx, FW_LINK_SIM, l->tx, n);
}

/* Appends the decimal digits of v to s (NUL-terminated): no printf, which would pull stdio and
 * the heap into the bare-metal image. s must have room for 10 more characters. */
static void append_uint(char *s, uint32_t v)
{
    char digits[10];
    size_t n = 0, end = strlen(s);
    do {
        digits[n++] = (char)('0' + v % 10U);
        v /= 10U;
    } while (v != 0U);
    while (n > 0U) {
        s[end++] = digits[--n];
    }
    s[end] = '\0';
}

static void on_events(fw_link *l, unsigned ev)
{
    char text[MAVLINK_MSG_STATUSTEXT_FIELD_TEXT_LEN];
    if (ev & FW_EV_ENTER_FAILSAFE) {
        static const char head[] = "FAILSAFE: no state for ", tail[] = " ms, motors 0%";
        memcpy(text, head, sizeof(head));
        append_uint(text, (l->core.failsafe_us / 1000U) % 100000UL); /* fits the 50 chars */
        memcpy(text + strlen(text), tail, sizeof(tail));
        send_statustext(l, MAV_SEVERITY_CRITICAL, text);
    }
    if (ev & FW_EV_LEAVE_FAILSAFE) {
        send_statustext(l, MAV_SEVERITY_NOTICE, "failsafe cleared: valid state received");
        ev |= FW_EV_HEARTBEAT; /* report the new status at once */
    }
    if (ev & FW_EV_SAFE_OUTPUT) {
        send_safe_output(l);
    }
    if (ev & FW_EV_HEARTBEAT) {
        fw_services_heartbeat(l, FW_LINK_SIM);
        fw_services_heartbeat(l, FW_LINK_GCS);
    }
    if (ev & FW_EV_STATUS) {
        fw_services_sys_status(l, FW_LINK_SIM);
        fw_services_sys_status(l, FW_LINK_GCS);
    }
}

void fw_link_rx_status_init(fw_link *l, mavlink_status_t *st)
{
    memset(st, 0, sizeof(*st));
    if (l->signing_on) {
        st->signing = &l->signing;
        st->signing_streams = &l->streams; /* shared: replay protection spans frames */
    }
}

/* noinline: were it inlined into the transport's loop (one translation unit, or LTO), the
 * parser's locals (the signature check's SHA-256 state) would stay on the stack under the
 * policy call that follows a frame. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
uint8_t fw_link_parse_char(mavlink_message_t *work, mavlink_status_t *st, uint8_t c)
{
    return mavlink_frame_char_buffer(work, st, c, NULL, NULL);
}

/* Whether some CRC_EXTRA byte makes the frame's checksum hold: all that can be checked of a
 * message this build has no definition for (a random corruption passes 1 time in 256). */
static int crc_fits_some_extra(const mavlink_message_t *f)
{
    uint8_t hdr[MAVLINK_CORE_HEADER_LEN];
    uint16_t partial, crc;
    uint16_t wire = (uint16_t)(f->ck[0] | (f->ck[1] << 8));
    unsigned x;
    hdr[0] = f->len;
    hdr[1] = f->incompat_flags;
    hdr[2] = f->compat_flags;
    hdr[3] = f->seq;
    hdr[4] = f->sysid;
    hdr[5] = f->compid;
    hdr[6] = (uint8_t)(f->msgid & 0xFFU);
    hdr[7] = (uint8_t)((f->msgid >> 8) & 0xFFU);
    hdr[8] = (uint8_t)((f->msgid >> 16) & 0xFFU);
    crc_init(&partial);
    crc_accumulate_buffer(&partial, (const char *)hdr, sizeof(hdr));
    crc_accumulate_buffer(&partial, _MAV_PAYLOAD(f), f->len);
    for (x = 0; x < 256U; x++) {
        crc = partial;
        crc_accumulate((uint8_t)x, &crc);
        if (crc == wire) {
            return 1;
        }
    }
    return 0;
}

static void count_rejected(fw_link *l, uint8_t framing, const mavlink_message_t *frame)
{
    if (framing != MAVLINK_FRAMING_BAD_SIGNATURE) {
        fw_core_count(&l->core, FWC_MALFORMED); /* bad CRC, unknown message id */
    } else if (!(frame->incompat_flags & MAVLINK_IFLAG_SIGNED)) {
        fw_core_count(&l->core, FWC_UNSIGNED);
    } else if (l->signing.last_status == MAVLINK_SIGNING_STATUS_REPLAY ||
               l->signing.last_status == MAVLINK_SIGNING_STATUS_OLD_TIMESTAMP) {
        fw_core_count(&l->core, FWC_REPLAY);
    } else {
        fw_core_count(&l->core, FWC_BAD_SIGNATURE);
    }
}

int fw_link_on_rejected(fw_link *l, uint8_t framing, const mavlink_message_t *frame)
{
    if (framing == MAVLINK_FRAMING_BAD_CRC && mavlink_get_msg_entry(frame->msgid) == NULL &&
        crc_fits_some_extra(frame)) {
        if (!l->signing_on || ((frame->incompat_flags & MAVLINK_IFLAG_SIGNED) &&
                               l->signing.last_status == MAVLINK_SIGNING_STATUS_OK)) {
            fw_core_count(&l->core, FWC_FOREIGN_DIALECT);
            return 1;
        }
        framing = MAVLINK_FRAMING_BAD_SIGNATURE; /* unsigned or mis-signed: counted as such */
    }
    count_rejected(l, framing, frame);
    return 0;
}

void fw_link_on_mavlink1(fw_link *l, fw_link_id from, uint64_t now_us)
{
    fw_core_count(&l->core, FWC_MAVLINK1);
    if (now_us >= l->next_notice_us[from]) {
        l->next_notice_us[from] = now_us + FW_NOTICE_PERIOD_MS * 1000ULL;
        fw_link_statustext(l, from, MAV_SEVERITY_WARNING,
                           "MAVLink 1 dropped: this vehicle needs MAVLink 2");
    }
}

/* Splits a datagram into frames (other dialects' skipped, *foreign set). Returns the frame
 * count, or -1 (counted) when any byte of it is not part of a valid, acceptable frame. */
static int parse_datagram(fw_link *l, fw_link_id from, const uint8_t *buf, size_t len,
                          uint64_t now_us, mavlink_message_t frames[FW_MAX_FRAMES_PER_DATAGRAM],
                          int *foreign)
{
    mavlink_status_t st;
    mavlink_message_t work;
    int n = 0;
    size_t i;
    fw_link_rx_status_init(l, &st);
    memset(&work, 0, sizeof(work));
    *foreign = 0;
    for (i = 0; i < len; i++) {
        uint8_t r;
        int idle = st.parse_state == MAVLINK_PARSE_STATE_UNINIT ||
                   st.parse_state == MAVLINK_PARSE_STATE_IDLE;
        if (idle && buf[i] != MAVLINK_STX) {
            /* Junk between frames, or a MAVLink 1 frame (ODOMETRY does not exist in v1). */
            if (buf[i] == MAVLINK_STX_MAVLINK1) {
                fw_link_on_mavlink1(l, from, now_us);
            } else {
                fw_core_count(&l->core, FWC_MALFORMED);
            }
            return -1;
        }
        if (idle && n == FW_MAX_FRAMES_PER_DATAGRAM) {
            fw_core_count(&l->core, FWC_MALFORMED);
            return -1;
        }
        r = mavlink_frame_char_buffer(&work, &st, buf[i], &frames[n], NULL);
        if (r == MAVLINK_FRAMING_OK) {
            n++;
        } else if (r != MAVLINK_FRAMING_INCOMPLETE) {
            if (!fw_link_on_rejected(l, r, &frames[n])) {
                return -1;
            }
            *foreign = 1;
        }
    }
    if (!(st.parse_state == MAVLINK_PARSE_STATE_UNINIT ||
          st.parse_state == MAVLINK_PARSE_STATE_IDLE) || (n == 0 && !*foreign)) {
        fw_core_count(&l->core, FWC_MALFORMED); /* truncated, or empty */
        return -1;
    }
    return n;
}

int fw_link_decode_target(fw_link *l, const mavlink_message_t *m, float target[3])
{
    mavlink_set_position_target_local_ned_t t;
    mavlink_msg_set_position_target_local_ned_decode(m, &t);
    if (t.target_system != l->sysid ||
        (t.target_component != 0U && t.target_component != FW_COMPID)) {
        fw_core_count(&l->core, FWC_DROP_SYSID);
        return -1;
    }
    if (t.coordinate_frame != MAV_FRAME_LOCAL_NED ||
        (t.type_mask & FW_TYPEMASK_IGNORE_POSITION) != 0U) {
        fw_core_count(&l->core, FWC_DROP_FRAME);
        return -1;
    }
    target[0] = t.x;
    target[1] = t.y;
    target[2] = t.z;
    return fw_core_check_target(&l->core, target);
}

/* Field by field with the generated getters: the whole decoded ODOMETRY struct (232 bytes,
 * mostly covariances we ignore) would sit on the stack under the policy call. */
static int decode_state(fw_link *l, const mavlink_message_t *m, fw_state_msg *s)
{
    if (m->sysid != l->sysid) {
        /* The simulator is a component of this vehicle: it speaks with our system id. */
        fw_core_count(&l->core, FWC_DROP_SYSID);
        return -1;
    }
    if (mavlink_msg_odometry_get_frame_id(m) != MAV_FRAME_LOCAL_NED ||
        mavlink_msg_odometry_get_child_frame_id(m) != MAV_FRAME_BODY_FRD) {
        fw_core_count(&l->core, FWC_DROP_FRAME);
        return -1;
    }
    s->time_usec = mavlink_msg_odometry_get_time_usec(m);
    s->state.pos_ned[0] = mavlink_msg_odometry_get_x(m);
    s->state.pos_ned[1] = mavlink_msg_odometry_get_y(m);
    s->state.pos_ned[2] = mavlink_msg_odometry_get_z(m);
    (void)mavlink_msg_odometry_get_q(m, s->state.q_wxyz);
    s->state.vel_frd[0] = mavlink_msg_odometry_get_vx(m);
    s->state.vel_frd[1] = mavlink_msg_odometry_get_vy(m);
    s->state.vel_frd[2] = mavlink_msg_odometry_get_vz(m);
    s->state.rates_frd[0] = mavlink_msg_odometry_get_rollspeed(m);
    s->state.rates_frd[1] = mavlink_msg_odometry_get_pitchspeed(m);
    s->state.rates_frd[2] = mavlink_msg_odometry_get_yawspeed(m);
    return 0;
}

void fw_link_on_state_frame(fw_link *l, const mavlink_message_t *m, const float *pending,
                            uint64_t now_us)
{
    fw_state_msg *s = &l->rx_state;
    fw_reply *reply = &l->rx_reply;
    unsigned ev = 0U;
    fw_state_result res = FW_STATE_REJECTED;
    if (decode_state(l, m, s) == 0) {
        res = fw_core_on_state(&l->core, s, pending, now_us, reply, &ev);
    }
    if (pending != NULL && res != FW_STATE_ACCEPTED) {
        fw_core_count(&l->core, FWC_TARGETS_DROPPED); /* travels with its state */
    }
    if (res == FW_STATE_ACCEPTED) {
        send_controls(l, reply);
        fw_core_count(&l->core, FWC_CONTROLS_SENT);
        if (now_us >= l->next_telemetry_us) { /* after the answer: never delays a step */
            l->next_telemetry_us = now_us + FW_TELEMETRY_PERIOD_MS * 1000ULL;
            fw_services_telemetry(l, s, now_us);
        }
    } else if (res == FW_STATE_DUPLICATE) {
        send_controls(l, reply);
        fw_core_count(&l->core, FWC_CONTROLS_RESENT);
    }
    on_events(l, ev);
}

void fw_link_on_paired_state(fw_link *l, const mavlink_message_t *m, fw_pairing pairing,
                             const float *pending, uint64_t now_us)
{
    if (pairing == FW_PAIR_REJECTED) {
        /* Its own target was refused: flying it toward the previous one would pair a new state
         * with a stale target. */
        fw_core_count(&l->core, FWC_DROP_TARGET_REJECTED);
        return;
    }
    fw_link_on_state_frame(l, m, pairing == FW_PAIR_TARGET ? pending : NULL, now_us);
}

void fw_link_on_other_frame(fw_link *l, fw_link_id from, const mavlink_message_t *m,
                            uint64_t now_us)
{
    (void)now_us;
    if (m->msgid != MAVLINK_MSG_ID_HEARTBEAT && !fw_services_on_frame(l, from, m)) {
        fw_core_count(&l->core, FWC_UNKNOWN_MSG);
    }
}

/* The ground station's datagram: everything but setpoints, which never fly (README
 * "Routing": the simulator link owns the flight). */
static void on_gcs_frames(fw_link *l, const mavlink_message_t *frames, int n, uint64_t now_us)
{
    int i;
    for (i = 0; i < n; i++) {
        const mavlink_message_t *m = &frames[i];
        if (m->msgid == MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED ||
            m->msgid == MAVLINK_MSG_ID_ODOMETRY) {
            fw_core_count(&l->core, FWC_GCS_SETPOINTS);
        } else {
            fw_link_on_other_frame(l, FW_LINK_GCS, m, now_us);
        }
    }
}

void fw_link_on_datagram(fw_link *l, fw_link_id from, const uint8_t *buf, size_t len,
                         uint64_t now_us)
{
    mavlink_message_t frames[FW_MAX_FRAMES_PER_DATAGRAM];
    float pending[3];
    fw_pairing pairing = FW_PAIR_NONE;
    int i, n, foreign;
    if (from == FW_LINK_GCS) {
        fw_core_count(&l->core, FWC_GCS_DATAGRAMS);
        n = parse_datagram(l, from, buf, len, now_us, frames, &foreign);
        on_gcs_frames(l, frames, n, now_us);
        return;
    }
    fw_core_count(&l->core, FWC_DATAGRAMS);
    fw_core_note_rx(&l->core, now_us);
    n = parse_datagram(l, from, buf, len, now_us, frames, &foreign);
    for (i = 0; i < n; i++) {
        const mavlink_message_t *m = &frames[i];
        if (m->msgid == MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED) {
            pairing = fw_link_decode_target(l, m, pending) == 0 ? FW_PAIR_TARGET : FW_PAIR_REJECTED;
        } else if (m->msgid == MAVLINK_MSG_ID_ODOMETRY) {
            fw_link_on_paired_state(l, m, pairing, pending, now_us);
            pairing = FW_PAIR_NONE;
        } else {
            fw_link_on_other_frame(l, from, m, now_us);
        }
    }
    /* A target on its own is committed; not when another dialect's frame was skipped, which
     * could be this datagram's state with a corrupted message id. */
    if (pairing == FW_PAIR_TARGET && !foreign) {
        fw_core_commit_target(&l->core, pending);
    } else if (pairing == FW_PAIR_TARGET) {
        fw_core_count(&l->core, FWC_TARGETS_DROPPED);
    }
}

int fw_link_tick(fw_link *l, uint64_t now_us)
{
    unsigned ev = fw_core_tick(&l->core, now_us);
    on_events(l, ev);
    if (ev & FW_EV_COUNTERS) {
        send_counters(l, now_us);
        return 1;
    }
    return 0;
}
