/* test_fw_link.c - unit tests of fw_link/fw_core with a fake clock and captured output.
 *
 * The Python tests drive the real process over UDP; these pin down what needs an exact clock
 * (the failsafe deadline to the microsecond) and run under ASan + UBSan in `make test`.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fw_link.h"
#include "fw_stream.h"

#define SIM_CHAN MAVLINK_COMM_2 /* the "simulator" packs on a channel the firmware does not use */
#define SIM_COMPID 197
#define MS 1000ULL

static int g_failures;
#define CHECK(cond)                                                          \
    do {                                                                     \
        if (!(cond)) {                                                       \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
            g_failures++;                                                    \
        }                                                                    \
    } while (0)

/* Captured firmware output, decoded. */
static int g_controls, g_safe, g_statustext, g_named;
static uint64_t g_last_time;
static float g_last_pwm[4];

static void capture(void *ctx, fw_link_id to, const uint8_t *buf, size_t len)
{
    mavlink_status_t st;
    mavlink_message_t work, m;
    size_t i;
    (void)ctx;
    if (to != FW_LINK_SIM) {
        return;
    }
    memset(&st, 0, sizeof(st));
    for (i = 0; i < len; i++) {
        if (mavlink_frame_char_buffer(&work, &st, buf[i], &m, NULL) != MAVLINK_FRAMING_OK) {
            continue;
        }
        if (m.msgid == MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS) {
            mavlink_hil_actuator_controls_t c;
            mavlink_msg_hil_actuator_controls_decode(&m, &c);
            if (c.time_usec == 0U) {
                g_safe++;
            } else {
                g_controls++;
                g_last_time = c.time_usec;
                memcpy(g_last_pwm, c.controls, sizeof(g_last_pwm));
            }
        } else if (m.msgid == MAVLINK_MSG_ID_STATUSTEXT) {
            g_statustext++;
        } else if (m.msgid == MAVLINK_MSG_ID_NAMED_VALUE_INT) {
            g_named++;
        }
    }
}

/* One step datagram as the simulator sends it: target (z = target_z) then ODOMETRY. */
static size_t step_datagram_to(uint8_t *buf, uint8_t sysid, uint64_t time_usec, float qw,
                               float target_z)
{
    mavlink_message_t m;
    size_t n = 0;
    const float q[4] = {qw, 0.0f, 0.0f, 0.0f};
    float cov[21];
    memset(cov, 0, sizeof(cov));
    mavlink_msg_set_position_target_local_ned_pack_chan(
        sysid, SIM_COMPID, SIM_CHAN, &m, (uint32_t)(time_usec / 1000U), sysid, 0,
        MAV_FRAME_LOCAL_NED, 0x0FF8, 0.0f, 0.0f, target_z, 0, 0, 0, 0, 0, 0, 0, 0);
    n += mavlink_msg_to_send_buffer(buf + n, &m);
    mavlink_msg_odometry_pack_chan(sysid, SIM_COMPID, SIM_CHAN, &m, time_usec, MAV_FRAME_LOCAL_NED,
                                   MAV_FRAME_BODY_FRD, 0.1f, 0.0f, -1.6f, q, 0, 0, 0, 0, 0, 0,
                                   cov, cov, 0, MAV_ESTIMATOR_TYPE_NAIVE, 100);
    n += mavlink_msg_to_send_buffer(buf + n, &m);
    return n;
}

static size_t step_datagram(uint8_t *buf, uint8_t sysid, uint64_t time_usec, float qw)
{
    return step_datagram_to(buf, sysid, time_usec, qw, -1.7f);
}

static void init(fw_link *l, int signing, uint64_t now)
{
    fw_args a;
    memset(&a, 0, sizeof(a));
    a.sysid = 1;
    a.failsafe_ms = 200;
    a.signing = signing;
    memset(a.signing_key, 0x11, sizeof(a.signing_key));
    fw_link_init(l, &a, now, 1700000000000000ULL, capture, NULL);
    g_controls = g_safe = g_statustext = g_named = 0;
}

static void test_step_duplicate_stale_nan(void)
{
    static fw_link l;
    uint8_t buf[600];
    size_t n;
    float first[4];
    init(&l, 0, 0);
    n = step_datagram(buf, 1, 100000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 10 * MS);
    CHECK(g_controls == 1 && g_last_time == 100000U);
    CHECK(l.core.mode == FW_MODE_ACTIVE);
    memcpy(first, g_last_pwm, sizeof(first));
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 20 * MS); /* duplicate: cached answer, bit-identical */
    CHECK(g_controls == 2 && memcmp(first, g_last_pwm, sizeof(first)) == 0);
    CHECK(l.core.counters[FWC_DROP_DUPLICATE] == 1);
    n = step_datagram(buf, 1, 50000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 30 * MS);
    CHECK(g_controls == 2 && l.core.counters[FWC_DROP_STALE] == 1);
    n = step_datagram(buf, 1, 150000, NAN);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 40 * MS);
    CHECK(g_controls == 2 && l.core.counters[FWC_DROP_NONFINITE] == 1);
    n = step_datagram(buf, 2, 160000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 50 * MS);
    CHECK(g_controls == 2 && l.core.counters[FWC_DROP_SYSID] >= 1);
    CHECK(l.core.counters[FWC_STATES_ACCEPTED] == 1);
}

/* Issue 19 case 4: a zero or non-unit quaternion is a rejected state (and holds no failsafe
 * off); a state whose own target was refused is not flown toward the previous target. */
static void test_quaternion_and_rejected_target(void)
{
    static fw_link l;
    uint8_t buf[600];
    size_t n;
    init(&l, 0, 0);
    n = step_datagram(buf, 1, 100000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 10 * MS);
    CHECK(g_controls == 1);
    n = step_datagram(buf, 1, 150000, 0.0f); /* zero quaternion */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 20 * MS);
    n = step_datagram(buf, 1, 200000, 1.001f); /* |q|^2 - 1 = 0.002 > 2^-10 */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 30 * MS);
    n = step_datagram(buf, 1, 250000, -1.01f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 40 * MS);
    CHECK(g_controls == 1 && l.core.counters[FWC_DROP_QUATERNION] == 3);
    fw_link_tick(&l, 10 * MS + 200 * MS); /* rejected states did not refresh the deadline */
    CHECK(l.core.mode == FW_MODE_FAILSAFE);
    n = step_datagram(buf, 1, 300000, 1.0004f); /* |q|^2 - 1 = 0.0008: within tolerance */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 220 * MS);
    CHECK(g_controls == 2 && l.core.mode == FW_MODE_ACTIVE);
    n = step_datagram_to(buf, 1, 350000, 1.0f, NAN); /* its target refused: not flown */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 230 * MS);
    n = step_datagram_to(buf, 1, 400000, 1.0f, INFINITY);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 240 * MS);
    CHECK(g_controls == 2 && l.core.counters[FWC_DROP_TARGET_REJECTED] == 2);
    CHECK(l.core.target_ned[2] == -1.7f);
    CHECK(l.core.counters[FWC_STATES_ACCEPTED] == 2);
}

static void test_failsafe_deadline_exact(void)
{
    static fw_link l;
    uint8_t buf[600];
    size_t n;
    init(&l, 0, 0);
    n = step_datagram(buf, 1, 100000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 100 * MS);
    fw_link_tick(&l, 100 * MS + 200 * MS - 1U); /* one microsecond early: still active */
    CHECK(l.core.mode == FW_MODE_ACTIVE && g_safe == 0);
    CHECK(fw_core_wait_us(&l.core, 100 * MS + 200 * MS - 1U) == 1U);
    fw_link_tick(&l, 100 * MS + 200 * MS); /* deadline: failsafe, safe output, text at once */
    CHECK(l.core.mode == FW_MODE_FAILSAFE && g_safe == 1 && g_statustext == 1);
    fw_link_tick(&l, 100 * MS + 250 * MS); /* one control period later: safe output again */
    CHECK(g_safe == 2);
    n = step_datagram(buf, 1, 200000, 1.0f); /* a valid state ends it */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 400 * MS);
    CHECK(l.core.mode == FW_MODE_ACTIVE && g_statustext == 2 && g_controls == 2);
    CHECK(l.core.counters[FWC_FAILSAFE_ENTRIES] == 1);
}

static void test_malformed_and_counters_message(void)
{
    static fw_link l;
    uint8_t buf[600];
    size_t n;
    init(&l, 0, 0);
    n = step_datagram(buf, 1, 100000, 1.0f);
    buf[n - 4] ^= 0x40; /* corrupt the odometry payload */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 1 * MS);
    CHECK(g_controls == 0 && l.core.counters[FWC_MALFORMED] == 1);
    CHECK(l.core.have_target == 0); /* the target in the same datagram was not applied */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, 0, 2 * MS);
    CHECK(l.core.counters[FWC_MALFORMED] == 2);
    fw_link_tick(&l, 1000 * MS);
    CHECK(g_named == FWC_COUNT);
}

/* From here on the simulator's channel signs with the firmware's key (0x11 * 32), with a
 * timestamp just past the firmware's, as a signed peer would. */
static void sign_sim_channel(mavlink_status_t *sim, mavlink_signing_t *signing, const fw_link *l)
{
    memset(signing, 0, sizeof(*signing));
    memset(signing->secret_key, 0x11, sizeof(signing->secret_key));
    signing->flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    signing->link_id = 1;
    signing->timestamp = l->signing.timestamp + 1U;
    sim->signing = signing;
}

static void test_signing(void)
{
    static fw_link l;
    mavlink_signing_t sim_signing;
    mavlink_status_t *sim = mavlink_get_channel_status(SIM_CHAN);
    uint8_t buf[600];
    size_t n;
    init(&l, 1, 0);
    n = step_datagram(buf, 1, 100000, 1.0f); /* unsigned */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 1 * MS);
    CHECK(g_controls == 0 && l.core.counters[FWC_UNSIGNED] == 1);
    sign_sim_channel(sim, &sim_signing, &l);
    n = step_datagram(buf, 1, 100000, 1.0f); /* signed with the right key */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 2 * MS);
    CHECK(g_controls == 1);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 3 * MS); /* replayed */
    CHECK(g_controls == 1 && l.core.counters[FWC_REPLAY] == 1);
    n = step_datagram(buf, 1, 200000, 1.0f);
    buf[n - 1] ^= 0x01; /* signature altered */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 4 * MS);
    CHECK(g_controls == 1 && l.core.counters[FWC_BAD_SIGNATURE] == 1);
    sim->signing = NULL;
}

/* The UART path: bytes one at a time through fw_stream (the PIL image's transport). */
static void feed(fw_stream *s, fw_link *l, const uint8_t *buf, size_t n, uint64_t now)
{
    size_t i;
    for (i = 0; i < n; i++) {
        fw_stream_feed(s, l, buf[i], now);
    }
}

static void test_stream_resync(void)
{
    static fw_link l;
    static fw_stream s;
    uint8_t buf[600], junk[300];
    size_t n, i;
    init(&l, 0, 0);
    fw_stream_init(&s, &l);
    n = step_datagram(buf, 1, 100000, 1.0f);
    feed(&s, &l, buf, n, 1 * MS);
    CHECK(g_controls == 1 && g_last_time == 100000U);
    /* Junk with start markers and a maximal length byte: a false frame that swallows the next
     * step's first bytes. The next clean step is still answered: rescanning finds it. */
    for (i = 0; i < sizeof(junk); i++) {
        junk[i] = (uint8_t)(i * 37U + 11U);
    }
    junk[sizeof(junk) - 3] = MAVLINK_STX;
    junk[sizeof(junk) - 2] = 0xFF;
    junk[sizeof(junk) - 1] = 0x00;
    feed(&s, &l, junk, sizeof(junk), 2 * MS);
    n = step_datagram(buf, 1, 150000, 1.0f);
    feed(&s, &l, buf, n, 3 * MS);
    CHECK(g_controls == 2 && g_last_time == 150000U);
    CHECK(l.core.counters[FWC_JUNK_BYTES] > 0 && l.core.counters[FWC_MALFORMED] > 0);
    /* A truncated step (the state cut short), then the same step again, whole. */
    n = step_datagram(buf, 1, 200000, 1.0f);
    feed(&s, &l, buf, n - 40U, 4 * MS);
    CHECK(g_controls == 2);
    feed(&s, &l, buf, n, 5 * MS);
    CHECK(g_controls == 3 && g_last_time == 200000U);
}

static void test_stream_pairing_and_nan(void)
{
    static fw_link l;
    static fw_stream s;
    uint8_t buf[600];
    size_t n, target_len;
    init(&l, 0, 0);
    fw_stream_init(&s, &l);
    n = step_datagram(buf, 1, 100000, 1.0f);
    target_len = 65U; /* the SET_POSITION_TARGET_LOCAL_NED frame: 53-byte payload + 12 */
    buf[20] ^= 0x01;            /* corrupt the target: its CRC fails */
    feed(&s, &l, buf, n, 1 * MS);
    CHECK(g_controls == 0 && l.core.counters[FWC_DROP_UNPAIRED] == 1);
    CHECK(l.core.have_target == 0); /* and the intact state did not fly to an old target */
    n = step_datagram(buf, 1, 100000, 1.0f);
    feed(&s, &l, buf + target_len, n - target_len, 2 * MS); /* a state with no target */
    CHECK(g_controls == 0 && l.core.counters[FWC_DROP_UNPAIRED] == 2);
    n = step_datagram(buf, 1, 150000, NAN);
    feed(&s, &l, buf, n, 3 * MS);
    CHECK(g_controls == 0 && l.core.counters[FWC_DROP_NONFINITE] == 1);
    n = step_datagram(buf, 1, 200000, 1.0f);
    feed(&s, &l, buf, n, 4 * MS);
    CHECK(g_controls == 1 && g_last_time == 200000U && l.core.have_target == 1);
    n = step_datagram_to(buf, 1, 250000, 1.0f, NAN); /* its target refused: not flown */
    feed(&s, &l, buf, n, 5 * MS);
    n = step_datagram(buf, 1, 300000, 0.0f); /* zero quaternion */
    feed(&s, &l, buf, n, 6 * MS);
    CHECK(g_controls == 1 && l.core.counters[FWC_DROP_TARGET_REJECTED] == 1);
    CHECK(l.core.counters[FWC_DROP_QUATERNION] == 1);
}

static void test_stream_signing(void)
{
    static fw_link l;
    static fw_stream s;
    mavlink_signing_t sim_signing;
    mavlink_status_t *sim = mavlink_get_channel_status(SIM_CHAN);
    uint8_t buf[600];
    size_t n;
    init(&l, 1, 0);
    fw_stream_init(&s, &l);
    n = step_datagram(buf, 1, 100000, 1.0f); /* unsigned */
    feed(&s, &l, buf, n, 1 * MS);
    CHECK(g_controls == 0 && l.core.counters[FWC_UNSIGNED] == 2);
    sign_sim_channel(sim, &sim_signing, &l);
    n = step_datagram(buf, 1, 100000, 1.0f);
    feed(&s, &l, buf, n, 2 * MS);
    CHECK(g_controls == 1);
    feed(&s, &l, buf, n, 3 * MS); /* replayed */
    CHECK(g_controls == 1 && l.core.counters[FWC_REPLAY] >= 1);
    sim->signing = NULL;
}

int main(void)
{
    test_step_duplicate_stale_nan();
    test_quaternion_and_rejected_target();
    test_failsafe_deadline_exact();
    test_malformed_and_counters_message();
    test_signing();
    test_stream_resync();
    test_stream_pairing_and_nan();
    test_stream_signing();
    if (g_failures) {
        fprintf(stderr, "test_fw_link: %d failure(s)\n", g_failures);
        return 1;
    }
    printf("test_fw_link: all checks passed\n");
    return 0;
}
