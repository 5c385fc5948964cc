/* fw_args.h - the firmware's command line.
 *
 *   quadpilot_fw --bind 127.0.0.1:PORT --peer 127.0.0.1:PORT [--sysid N] [--failsafe-ms N]
 *                [--signing-key FILE] [--gcs 127.0.0.1:PORT | --gcs-bind 127.0.0.1:PORT]
 *
 * Only loopback is accepted: the firmware is a simulator component and must never be reachable
 * from (or talk to) another host. PORT 0 for --bind lets the kernel choose; the chosen port is
 * printed on stdout in the "ready" line so a test harness can run many firmwares without races.
 */
#ifndef FW_ARGS_H
#define FW_ARGS_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FW_DEFAULT_SYSID 1
#define FW_DEFAULT_FAILSAFE_MS 200
#define FW_SIGNING_KEY_LEN 32

/* The ground-station link: none, a GCS listening at a port (we send to it, from a port of our
 * own, and take datagrams only from it), or a port we listen on (we answer its last sender). */
typedef enum { FW_GCS_NONE = 0, FW_GCS_PEER, FW_GCS_BIND } fw_gcs_mode;

typedef struct {
    uint16_t bind_port;
    fw_gcs_mode gcs;
    uint16_t gcs_port;
    uint16_t peer_port;
    uint8_t sysid;
    uint32_t failsafe_ms;
    int signing;                             /* 1 when --signing-key was given and read */
    uint8_t signing_key[FW_SIGNING_KEY_LEN];
} fw_args;

/* Parses argv into out. Returns 0 on success, 1 when --help was printed, -1 on an error
 * (already reported on stderr with the reason). */
int fw_parse_args(int argc, char **argv, fw_args *out);

#ifdef __cplusplus
}
#endif

#endif /* FW_ARGS_H */
