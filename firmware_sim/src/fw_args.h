/* fw_args.h - the firmware's command line.
 *
 *   quadpilot_fw --bind 127.0.0.1:PORT --peer 127.0.0.1:PORT [--sysid N] [--failsafe-ms N]
 *                [--signing-key FILE]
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

typedef struct {
    uint16_t bind_port;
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
