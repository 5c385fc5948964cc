/* test_fw_link.c - unit tests of fw_link/fw_core with a fake clock and captured output.
 *
 * The Python tests drive the real process over UDP; these pin down what needs an exact clock
 * (the failsafe deadline to the microsecond) and run under ASan + UBSan in `make test`.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fw_link.h"
#include "fw_params.h"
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

/* Captured firmware output, decoded (the ground-station link's counted apart). */
static int g_controls, g_safe, g_statustext, g_named;
static int g_param_values, g_acks, g_gcs_frames, g_mission_counts, g_versions;
static uint8_t g_last_ack_result;
static float g_last_param_value;
static uint64_t g_last_time;
static float g_last_pwm[4];

static void capture(void *ctx, fw_link_id to, const uint8_t *buf, size_t len)
{
    mavlink_status_t st;
    mavlink_message_t work, m;
    size_t i;
    (void)ctx;
    memset(&st, 0, sizeof(st));
    for (i = 0; i < len; i++) {
        if (mavlink_frame_char_buffer(&work, &st, buf[i], &m, NULL) != MAVLINK_FRAMING_OK) {
            continue;
        }
        if (to != FW_LINK_SIM) {
            g_gcs_frames++;
            continue;
        }
        if (m.msgid == MAVLINK_MSG_ID_PARAM_VALUE) {
            g_param_values++;
            g_last_param_value = mavlink_msg_param_value_get_param_value(&m);
        } else if (m.msgid == MAVLINK_MSG_ID_COMMAND_ACK) {
            g_acks++;
            g_last_ack_result = mavlink_msg_command_ack_get_result(&m);
        } else if (m.msgid == MAVLINK_MSG_ID_MISSION_COUNT) {
            g_mission_counts += 1 + mavlink_msg_mission_count_get_count(&m);
        } else if (m.msgid == MAVLINK_MSG_ID_AUTOPILOT_VERSION) {
            g_versions++;
        } else if (m.msgid == MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS) {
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
    g_param_values = g_acks = g_gcs_frames = g_mission_counts = g_versions = 0;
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

/* One frame of `msgid` from the ground station (sysid 255) into buf; returns its length. */
static size_t gcs_command(uint8_t *buf, uint16_t command, float p1, float p2, float p3)
{
    mavlink_message_t m;
    mavlink_msg_command_long_pack_chan(255, 190, SIM_CHAN, &m, 1, 1, command, 0, p1, p2, p3, 0, 0,
                                       0, 0);
    return mavlink_msg_to_send_buffer(buf, &m);
}

static size_t gcs_param_set(uint8_t *buf, const char *name, float value)
{
    mavlink_message_t m;
    char id[16];
    memset(id, 0, sizeof(id));
    memcpy(id, name, strlen(name));
    mavlink_msg_param_set_pack_chan(255, 190, SIM_CHAN, &m, 1, 1, id, value, MAV_PARAM_TYPE_REAL32);
    return mavlink_msg_to_send_buffer(buf, &m);
}

static void test_parameters_and_commands(void)
{
    static fw_link l;
    mavlink_message_t m;
    uint8_t buf[600];
    size_t n;
    init(&l, 0, 0);
    mavlink_msg_param_request_list_pack_chan(255, 190, SIM_CHAN, &m, 1, 1);
    n = mavlink_msg_to_send_buffer(buf, &m);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 1 * MS);
    CHECK(g_param_values == FWP_COUNT);
    n = gcs_param_set(buf, "QP_IDLE_MS", 5000.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 2 * MS);
    CHECK(l.core.idle_ms == 5000U && g_last_param_value == 5000.0f);
    n = gcs_param_set(buf, "QP_IDLE_MS", 999.5f); /* out of range: the value in force answers */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 3 * MS);
    CHECK(l.core.idle_ms == 5000U && g_last_param_value == 5000.0f);
    n = gcs_param_set(buf, "QP_STATUS_MS", NAN);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 4 * MS);
    CHECK(l.core.status_ms == FW_STATUS_PERIOD_MS && g_last_param_value == 1000.0f);
    CHECK(l.core.counters[FWC_PARAM_REFUSED] == 2 && g_statustext == 2);
    /* Commands: one ACK each. Arm without a state is denied; unknown ones unsupported. */
    n = gcs_command(buf, MAV_CMD_COMPONENT_ARM_DISARM, 1.0f, 0.0f, 0.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 5 * MS);
    CHECK(g_acks == 1 && g_last_ack_result == MAV_RESULT_DENIED);
    n = gcs_command(buf, MAV_CMD_NAV_TAKEOFF, 0.0f, 0.0f, 0.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 6 * MS);
    CHECK(g_acks == 2 && g_last_ack_result == MAV_RESULT_UNSUPPORTED);
    n = gcs_command(buf, MAV_CMD_REQUEST_MESSAGE, (float)MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 7 * MS);
    CHECK(g_acks == 3 && g_last_ack_result == MAV_RESULT_ACCEPTED && g_versions == 1);
    n = gcs_command(buf, MAV_CMD_DO_SET_MODE, 1.0f, 4.0f, 3.0f); /* HOLD, on the ground */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 8 * MS);
    CHECK(g_acks == 4 && g_last_ack_result == MAV_RESULT_ACCEPTED);
    CHECK(l.core.flight_mode == FW_FLIGHT_HOLD);
    n = gcs_command(buf, MAV_CMD_DO_SET_MODE, 1.0f, 6.0f, 0.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 9 * MS);
    CHECK(l.core.flight_mode == FW_FLIGHT_OFFBOARD);
    n = gcs_command(buf, MAV_CMD_DO_SET_MODE, 1.0f, 5.0f, 0.0f); /* COPTER_MODE LOITER */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 9 * MS);
    CHECK(l.core.flight_mode == FW_FLIGHT_HOLD);
    n = gcs_command(buf, MAV_CMD_DO_SET_MODE, 1.0f, 4.0f, 0.0f); /* COPTER_MODE GUIDED */
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 9 * MS);
    CHECK(l.core.flight_mode == FW_FLIGHT_OFFBOARD);
    /* In flight: disarm needs force; forced, states get the safe output, disarmed. */
    n = step_datagram(buf, 1, 100000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 10 * MS);
    CHECK(g_controls == 1);
    n = gcs_command(buf, MAV_CMD_DO_SET_MODE, 1.0f, 4.0f, 3.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 11 * MS);
    CHECK(g_last_ack_result == MAV_RESULT_DENIED && l.core.flight_mode == FW_FLIGHT_OFFBOARD);
    n = gcs_command(buf, MAV_CMD_COMPONENT_ARM_DISARM, 0.0f, 0.0f, 0.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 12 * MS);
    CHECK(g_last_ack_result == MAV_RESULT_DENIED && fw_core_armed(&l.core));
    n = gcs_command(buf, MAV_CMD_COMPONENT_ARM_DISARM, 0.0f, FW_FORCE_DISARM_MAGIC, 0.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 13 * MS);
    CHECK(g_last_ack_result == MAV_RESULT_ACCEPTED && !fw_core_armed(&l.core));
    n = step_datagram(buf, 1, 150000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 14 * MS);
    CHECK(g_controls == 2 && g_last_pwm[0] == FW_SAFE_PWM);
    CHECK(l.core.counters[FWC_DISARMED_REPLIES] == 1);
    n = gcs_command(buf, MAV_CMD_COMPONENT_ARM_DISARM, 1.0f, 0.0f, 0.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 15 * MS);
    CHECK(g_last_ack_result == MAV_RESULT_ACCEPTED && fw_core_armed(&l.core));
    CHECK(g_acks == 11 && l.core.counters[FWC_COMMANDS] == 11);
    mavlink_msg_mission_request_list_pack_chan(255, 190, SIM_CHAN, &m, 1, 1, 0);
    n = mavlink_msg_to_send_buffer(buf, &m);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 16 * MS);
    CHECK(g_mission_counts == 1); /* one MISSION_COUNT, of 0 */
    /* A failsafe in the air (a stalled simulator) is still a flight: the mode stays, an
     * unforced disarm is denied, arming what is armed is no change. */
    (void)fw_core_tick(&l.core, 1000 * MS);
    CHECK(l.core.mode == FW_MODE_FAILSAFE && fw_core_in_flight(&l.core));
    CHECK(fw_core_set_flight_mode(&l.core, FW_FLIGHT_HOLD) == FW_REQ_DENIED_IN_FLIGHT);
    CHECK(fw_core_arm(&l.core, 0, 0) == FW_REQ_DENIED_IN_FLIGHT);
    CHECK(fw_core_arm(&l.core, 1, 0) == FW_REQ_OK);
    CHECK(fw_core_arm(&l.core, 0, 1) == FW_REQ_OK && !fw_core_in_flight(&l.core));
    CHECK(fw_core_set_flight_mode(&l.core, FW_FLIGHT_HOLD) == FW_REQ_OK);
}

/* Another dialect's frame (ArduPilot's AHRS, #163, CRC_EXTRA 127) before a step: skipped by its
 * length, the step flown; MAVLink 1 gets one notice a minute; the GCS link's setpoints are
 * ignored; idle, the safe output slows to 1 Hz. */
static void test_dialects_mavlink1_gcs_and_idle(void)
{
    static fw_link l;
    mavlink_message_t m;
    mavlink_status_t st;
    uint8_t buf[700];
    size_t n;
    memset(&st, 0, sizeof(st));
    init(&l, 0, 0);
    memset(&m, 0, sizeof(m));
    m.msgid = 163;
    memset(_MAV_PAYLOAD_NON_CONST(&m), 0x5A, 28);
    mavlink_finalize_message_buffer(&m, 1, 1, &st, 28, 28, 127);
    n = mavlink_msg_to_send_buffer(buf, &m);
    n += step_datagram(buf + n, 1, 100000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, n, 1 * MS);
    CHECK(g_controls == 1 && l.core.counters[FWC_FOREIGN_DIALECT] == 1);
    CHECK(l.core.counters[FWC_MALFORMED] == 0);
    buf[0] = MAVLINK_STX_MAVLINK1;
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, 20, 2 * MS);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, 20, 3 * MS);
    CHECK(l.core.counters[FWC_MAVLINK1] == 2 && g_statustext == 1);
    fw_link_on_datagram(&l, FW_LINK_SIM, buf, 20, 2 * MS + 60000 * MS);
    CHECK(g_statustext >= 2);
    init(&l, 0, 0);
    n = step_datagram(buf, 1, 100000, 1.0f);
    fw_link_on_datagram(&l, FW_LINK_GCS, buf, n, 1 * MS);
    CHECK(g_controls == 0 && l.core.counters[FWC_GCS_SETPOINTS] == 2);
    CHECK(l.core.have_target == 0 && l.core.counters[FWC_GCS_DATAGRAMS] == 1);
    init(&l, 0, 0); /* nothing received: idle from the start */
    fw_link_tick(&l, 0);
    fw_link_tick(&l, 500 * MS); /* the failsafe's own safe output, at once */
    CHECK(g_safe == 2);
    fw_link_tick(&l, 1000 * MS); /* not 20 Hz: the next one 1 s after the last */
    CHECK(g_safe == 2);
    fw_link_tick(&l, 1500 * MS);
    CHECK(g_safe == 3 && g_gcs_frames > 0); /* heartbeat and SYS_STATUS go to the GCS too */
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

/* The UART path: bytes through fw_stream (the PIL image's transport), in batches of 1 to 64
 * like the board's drain, so a frame split anywhere is parsed the same. */
static void feed(fw_stream *s, fw_link *l, const uint8_t *buf, size_t n, uint64_t now)
{
    size_t i = 0, batch = 1;
    while (i < n) {
        size_t k = n - i < batch ? n - i : batch;
        fw_stream_feed(s, l, buf + i, k, now);
        i += k;
        batch = batch % 64U + 7U;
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

/* fw_mavlink.h's table lookup against the library's own shift form of the CRC-16/MCRF4XX
 * step (checksum.h, hidden by HAVE_CRC_ACCUMULATE), for every checksum and byte. */
static void test_crc_table_is_the_shift_form(void)
{
    uint32_t crc, byte, wrong = 0;
    for (crc = 0; crc <= 0xFFFFU; crc++) {
        for (byte = 0; byte <= 0xFFU; byte++) {
            uint16_t table = (uint16_t)crc;
            uint8_t tmp = (uint8_t)(byte ^ (crc & 0xFFU));
            tmp ^= (uint8_t)(tmp << 4);
            crc_accumulate((uint8_t)byte, &table);
            wrong += table != (uint16_t)((crc >> 8) ^ ((uint32_t)tmp << 8) ^
                                         ((uint32_t)tmp << 3) ^ (tmp >> 4));
        }
    }
    CHECK(wrong == 0U);
}

/* fw_stream's payload runs leave the parser as the generated parser fed byte by byte does:
 * after every batch (1 to 64 bytes, splitting payloads anywhere) the state, index, checksum
 * and payload so far are the same, and every frame is acted on. */
static void test_stream_payload_runs_match_the_parser(void)
{
    static fw_link l;
    static fw_stream s;
    mavlink_status_t ref;
    mavlink_message_t ref_work;
    uint8_t buf[3 * 600];
    size_t n = 0, i = 0, j, batch = 1;
    int k, mismatches = 0;
    init(&l, 0, 0);
    fw_stream_init(&s, &l);
    memset(&ref, 0, sizeof(ref));
    memset(&ref_work, 0, sizeof(ref_work));
    for (k = 0; k < 3; k++) {
        n += step_datagram(buf + n, 1, 100000U * (uint64_t)(k + 1), 1.0f);
    }
    while (i < n) {
        size_t b = n - i < batch ? n - i : batch;
        fw_stream_feed(&s, &l, buf + i, b, 1 * MS);
        for (j = i; j < i + b; j++) {
            (void)mavlink_frame_char_buffer(&ref_work, &ref, buf[j], NULL, NULL);
        }
        i += b;
        batch = batch % 64U + 5U;
        mismatches += s.status.parse_state != ref.parse_state ||
                      s.status.packet_idx != ref.packet_idx ||
                      s.work.checksum != ref_work.checksum || s.work.len != ref_work.len ||
                      memcmp(_MAV_PAYLOAD(&s.work), _MAV_PAYLOAD(&ref_work), ref.packet_idx);
    }
    CHECK(mismatches == 0);
    CHECK(g_controls == 3 && g_last_time == 300000U);
    CHECK(ref.packet_rx_success_count == 6U && s.status.packet_rx_success_count == 6U);
}

int main(void)
{
    test_step_duplicate_stale_nan();
    test_quaternion_and_rejected_target();
    test_parameters_and_commands();
    test_dialects_mavlink1_gcs_and_idle();
    test_failsafe_deadline_exact();
    test_malformed_and_counters_message();
    test_signing();
    test_stream_resync();
    test_stream_pairing_and_nan();
    test_stream_signing();
    test_crc_table_is_the_shift_form();
    test_stream_payload_runs_match_the_parser();
    if (g_failures) {
        fprintf(stderr, "test_fw_link: %d failure(s)\n", g_failures);
        return 1;
    }
    printf("test_fw_link: all checks passed\n");
    return 0;
}
