/* main.c - quadpilot_fw: the UDP socket, the clock and the event loop around fw_link.
 *
 * Single-threaded and allocation-free after start-up: one poll() loop that wakes for a datagram
 * or for the next timer (failsafe deadline, heartbeat, counters, safe output).
 */
#define _POSIX_C_SOURCE 200809L

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "fw_args.h"
#include "fw_link.h"

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static uint64_t clock_us(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (uint64_t)ts.tv_sec * 1000000ULL + (uint64_t)ts.tv_nsec / 1000ULL;
}

typedef struct {
    int fd;
    struct sockaddr_in peer;
} udp_ctx;

static void udp_send(void *ctx, const uint8_t *buf, size_t len)
{
    udp_ctx *u = (udp_ctx *)ctx;
    /* Losing a datagram is part of UDP; the peer resends (lockstep) or the failsafe acts. */
    (void)sendto(u->fd, buf, len, 0, (const struct sockaddr *)&u->peer, sizeof(u->peer));
}

static void loopback(struct sockaddr_in *a, uint16_t port)
{
    memset(a, 0, sizeof(*a));
    a->sin_family = AF_INET;
    a->sin_port = htons(port);
    a->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
}

static int open_socket(const fw_args *args, udp_ctx *u, uint16_t *bound_port)
{
    struct sockaddr_in local;
    socklen_t alen = sizeof(local);
    u->fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (u->fd < 0) {
        fprintf(stderr, "quadpilot_fw: socket: %s\n", strerror(errno));
        return -1;
    }
    loopback(&local, args->bind_port);
    if (bind(u->fd, (const struct sockaddr *)&local, sizeof(local)) != 0 ||
        getsockname(u->fd, (struct sockaddr *)&local, &alen) != 0) {
        fprintf(stderr, "quadpilot_fw: bind 127.0.0.1:%u: %s\n", (unsigned)args->bind_port,
                strerror(errno));
        close(u->fd);
        return -1;
    }
    *bound_port = ntohs(local.sin_port);
    loopback(&u->peer, args->peer_port);
    return 0;
}

/* The JSON names live here, in the Linux build's only printer: the bare-metal image sends the
 * short names and carries no strings it never prints. */
#define FW_COUNTER_JSON(id, json, short_name) json,
static const char *const fw_counter_json_name[FWC_COUNT] = {FW_COUNTER_LIST(FW_COUNTER_JSON)};
#undef FW_COUNTER_JSON

static void print_counters(const fw_core *c, FILE *f)
{
    int i;
    fputs("{\"event\": \"counters\", \"counters\": {", f);
    for (i = 0; i < FWC_COUNT; i++) {
        fprintf(f, "%s\"%s\": %lu", i ? ", " : "", fw_counter_json_name[i],
                (unsigned long)c->counters[i]);
    }
    fputs("}}\n", f);
    fflush(f);
}

static int from_peer(const struct sockaddr_in *src, const struct sockaddr_in *peer)
{
    return src->sin_family == AF_INET && src->sin_addr.s_addr == peer->sin_addr.s_addr &&
           src->sin_port == peer->sin_port;
}

int main(int argc, char **argv)
{
    static fw_link link; /* static: no large object on the stack, no malloc */
    fw_args args;
    udp_ctx u;
    uint16_t port = 0;
    struct sigaction sa;
    int rc = fw_parse_args(argc, argv, &args);
    if (rc != 0) {
        return rc > 0 ? 0 : 2;
    }
    if (open_socket(&args, &u, &port) != 0) {
        return 1;
    }
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    fw_link_init(&link, &args, clock_us(CLOCK_MONOTONIC), clock_us(CLOCK_REALTIME), udp_send, &u);
    printf("{\"event\": \"ready\", \"bind_port\": %u, \"peer_port\": %u, \"sysid\": %u, "
           "\"failsafe_ms\": %lu, \"signing\": %s}\n",
           (unsigned)port, (unsigned)args.peer_port, (unsigned)args.sysid,
           (unsigned long)args.failsafe_ms, args.signing ? "true" : "false");
    fflush(stdout);

    while (!g_stop) {
        uint8_t buf[2048]; /* > any 8 MAVLink 2 frames; longer datagrams are truncated = malformed */
        struct pollfd pfd;
        uint64_t now = clock_us(CLOCK_MONOTONIC);
        uint64_t wait_us;
        int timeout_ms;
        fw_link_tick(&link, now);
        wait_us = fw_core_wait_us(&link.core, clock_us(CLOCK_MONOTONIC));
        /* Round up, so a timer is never polled for just before it is due (a busy loop). */
        timeout_ms = (int)((wait_us + 999U) / 1000U);
        pfd.fd = u.fd;
        pfd.events = POLLIN;
        pfd.revents = 0;
        if (poll(&pfd, 1, timeout_ms) < 0) {
            if (errno == EINTR) {
                continue;
            }
            fprintf(stderr, "quadpilot_fw: poll: %s\n", strerror(errno));
            break;
        }
        if (pfd.revents & POLLIN) {
            struct sockaddr_in src;
            socklen_t slen = sizeof(src);
            ssize_t n = recvfrom(u.fd, buf, sizeof(buf), 0, (struct sockaddr *)&src, &slen);
            if (n < 0) {
                continue; /* e.g. ICMP port unreachable from an earlier send: harmless */
            }
            if (!from_peer(&src, &u.peer)) {
                fw_core_count(&link.core, FWC_FOREIGN);
                continue;
            }
            fw_link_on_datagram(&link, buf, (size_t)n, clock_us(CLOCK_MONOTONIC));
        }
    }
    print_counters(&link.core, stdout);
    close(u.fd);
    return 0;
}
