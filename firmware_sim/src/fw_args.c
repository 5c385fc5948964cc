/* fw_args.c - command line parsing for quadpilot_fw (see fw_args.h). */
#include "fw_args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char USAGE[] =
    "usage: quadpilot_fw --bind 127.0.0.1:PORT --peer 127.0.0.1:PORT [--sysid N]\n"
    "                    [--failsafe-ms N] [--signing-key FILE]\n"
    "                    [--gcs 127.0.0.1:PORT | --gcs-bind 127.0.0.1:PORT]\n"
    "\n"
    "Quadrotor flight-controller firmware for software-in-the-loop simulation. Speaks MAVLink 2\n"
    "over UDP on loopback only.\n"
    "  In : ODOMETRY (#331, frame LOCAL_NED, child frame BODY_FRD) with the vehicle state;\n"
    "       SET_POSITION_TARGET_LOCAL_NED (#84) with the target position.\n"
    "  Out: HIL_ACTUATOR_CONTROLS (#93): controls[0..3] = motor PWM duty in percent (0..100),\n"
    "       time_usec echoing the state it answers; HEARTBEAT at 1 Hz (MAV_TYPE_QUADROTOR);\n"
    "       STATUSTEXT on entering/leaving failsafe; NAMED_VALUE_INT counters at 1 Hz.\n"
    "\n"
    "  --bind 127.0.0.1:PORT   local UDP address (PORT 0: any free port, printed on stdout)\n"
    "  --peer 127.0.0.1:PORT   the simulator's address; datagrams from elsewhere are dropped\n"
    "  --sysid N               MAVLink system id of this vehicle, 1..255 (default 1); states must\n"
    "                          come from this system id, targets must address it\n"
    "  --failsafe-ms N         failsafe after N ms without a valid state, 1..60000 (default 200);\n"
    "                          failsafe output: all motors 0 %, disarmed, MAV_STATE_CRITICAL\n"
    "  --signing-key FILE      enable MAVLink 2 signing with the 32-byte secret key in FILE:\n"
    "                          unsigned, wrongly signed and replayed messages are rejected\n"
    "  --gcs 127.0.0.1:PORT    a ground station listening there (e.g. MAVProxy, QGroundControl\n"
    "                          on 14550) gets HEARTBEAT, SYS_STATUS, STATUSTEXT and answers to\n"
    "                          parameters and commands; its setpoints are never flown\n"
    "  --gcs-bind 127.0.0.1:PORT  the same, on a port we listen on (PORT 0: any), answering\n"
    "                          whoever sent last\n"
    "  --help                  show this text\n"
    "\n"
    "On SIGINT/SIGTERM the counters are printed on stdout as one JSON line and it exits 0.\n";

/* Parses an unsigned decimal in [lo, hi]; strict (no sign, no trailing characters). */
static int parse_uint(const char *s, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *end = NULL;
    unsigned long v;
    if (s == NULL || *s < '0' || *s > '9') {
        return -1;
    }
    errno = 0;
    v = strtoul(s, &end, 10);
    if (errno != 0 || *end != '\0' || v < lo || v > hi) {
        return -1;
    }
    *out = v;
    return 0;
}

/* "127.0.0.1:PORT" only: loopback is a rule, so any other host is refused. */
static int parse_loopback(const char *s, unsigned long min_port, uint16_t *port)
{
    static const char prefix[] = "127.0.0.1:";
    unsigned long v;
    if (s == NULL || strncmp(s, prefix, sizeof(prefix) - 1) != 0) {
        return -1;
    }
    if (parse_uint(s + sizeof(prefix) - 1, min_port, 65535UL, &v) != 0) {
        return -1;
    }
    *port = (uint16_t)v;
    return 0;
}

static int read_key(const char *path, uint8_t key[FW_SIGNING_KEY_LEN])
{
    uint8_t extra;
    size_t n;
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "quadpilot_fw: cannot open signing key %s: %s\n", path, strerror(errno));
        return -1;
    }
    n = fread(key, 1, FW_SIGNING_KEY_LEN, f);
    /* Exactly 32 bytes: a longer file is most likely a hex or base64 text, not the raw key. */
    if (n != FW_SIGNING_KEY_LEN || fread(&extra, 1, 1, f) != 0) {
        fclose(f);
        fprintf(stderr, "quadpilot_fw: signing key %s must hold exactly %d raw bytes\n", path,
                FW_SIGNING_KEY_LEN);
        return -1;
    }
    fclose(f);
    return 0;
}

int fw_parse_args(int argc, char **argv, fw_args *out)
{
    int i;
    int have_bind = 0, have_peer = 0;
    unsigned long v;
    memset(out, 0, sizeof(*out));
    out->sysid = FW_DEFAULT_SYSID;
    out->failsafe_ms = FW_DEFAULT_FAILSAFE_MS;
    for (i = 1; i < argc; i += 2) { /* every option takes one value */
        const char *a = argv[i];
        const char *val = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            fputs(USAGE, stdout);
            return 1;
        }
        if (val == NULL) {
            fprintf(stderr, "quadpilot_fw: %s needs a value (see --help)\n", a);
            return -1;
        }
        if (strcmp(a, "--bind") == 0) {
            if (parse_loopback(val, 0UL, &out->bind_port) != 0) {
                fprintf(stderr, "quadpilot_fw: --bind must be 127.0.0.1:PORT, got %s\n", val);
                return -1;
            }
            have_bind = 1;
        } else if (strcmp(a, "--peer") == 0) {
            if (parse_loopback(val, 1UL, &out->peer_port) != 0) {
                fprintf(stderr, "quadpilot_fw: --peer must be 127.0.0.1:PORT (1..65535), got %s\n",
                        val);
                return -1;
            }
            have_peer = 1;
        } else if (strcmp(a, "--gcs") == 0 || strcmp(a, "--gcs-bind") == 0) {
            int bind = strcmp(a, "--gcs-bind") == 0;
            if (out->gcs != FW_GCS_NONE ||
                parse_loopback(val, bind ? 0UL : 1UL, &out->gcs_port) != 0) {
                fprintf(stderr, "quadpilot_fw: one of --gcs/--gcs-bind, 127.0.0.1:PORT, got %s %s\n",
                        a, val);
                return -1;
            }
            out->gcs = bind ? FW_GCS_BIND : FW_GCS_PEER;
        } else if (strcmp(a, "--sysid") == 0) {
            if (parse_uint(val, 1UL, 255UL, &v) != 0) {
                fprintf(stderr, "quadpilot_fw: --sysid must be 1..255, got %s\n", val);
                return -1;
            }
            out->sysid = (uint8_t)v;
        } else if (strcmp(a, "--failsafe-ms") == 0) {
            if (parse_uint(val, 1UL, 60000UL, &v) != 0) {
                fprintf(stderr, "quadpilot_fw: --failsafe-ms must be 1..60000, got %s\n", val);
                return -1;
            }
            out->failsafe_ms = (uint32_t)v;
        } else if (strcmp(a, "--signing-key") == 0) {
            if (read_key(val, out->signing_key) != 0) {
                return -1;
            }
            out->signing = 1;
        } else {
            fprintf(stderr, "quadpilot_fw: unknown option %s (see --help)\n", a);
            return -1;
        }
    }
    if (!have_bind || !have_peer) {
        fprintf(stderr, "quadpilot_fw: --bind and --peer are required (see --help)\n");
        return -1;
    }
    return 0;
}
