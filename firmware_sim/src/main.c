/* main.c - quadpilot_fw: the UDP sockets, the clock and the event loop around fw_link.
 *
 * Single-threaded and allocation-free after start-up: one poll() loop that wakes for a datagram
 * or for the next timer (failsafe deadline, heartbeat, counters, safe output). The simulator's
 * socket is polled first, so a ground station's traffic never delays a lockstep step by more
 * than the one datagram in hand.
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
    int fd[FW_LINKS];    /* FW_LINK_SIM, FW_LINK_GCS (-1: no ground station) */
    struct sockaddr_in peer[FW_LINKS];
    int have_peer[FW_LINKS];
} udp_ctx;

static void udp_send(void *ctx, fw_link_id to, const uint8_t *buf, size_t len)
{
    udp_ctx *u = (udp_ctx *)ctx;
    if (u->fd[to] < 0 || !u->have_peer[to]) {
        return; /* no ground station configured, or none has spoken yet */
    }
    /* Losing a datagram is part of UDP; the peer resends (lockstep) or the failsafe acts. */
    (void)sendto(u->fd[to], buf, len, 0, (const struct sockaddr *)&u->peer[to],
                 sizeof(u->peer[to]));
}

static void loopback(struct sockaddr_in *a, uint16_t port)
{
    memset(a, 0, sizeof(*a));
    a->sin_family = AF_INET;
    a->sin_port = htons(port);
    a->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
}

/* A UDP socket bound to 127.0.0.1:port (0: any); the port it got into *bound. */
static int bind_loopback(uint16_t port, uint16_t *bound)
{
    struct sockaddr_in local;
    socklen_t alen = sizeof(local);
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        fprintf(stderr, "quadpilot_fw: socket: %s\n", strerror(errno));
        return -1;
    }
    loopback(&local, port);
    if (bind(fd, (const struct sockaddr *)&local, sizeof(local)) != 0 ||
        getsockname(fd, (struct sockaddr *)&local, &alen) != 0) {
        fprintf(stderr, "quadpilot_fw: bind 127.0.0.1:%u: %s\n", (unsigned)port, strerror(errno));
        close(fd);
        return -1;
    }
    *bound = ntohs(local.sin_port);
    return fd;
}

static int open_sockets(const fw_args *args, udp_ctx *u, uint16_t bound[FW_LINKS])
{
    memset(u, 0, sizeof(*u));
    u->fd[FW_LINK_GCS] = -1;
    bound[FW_LINK_GCS] = 0;
    u->fd[FW_LINK_SIM] = bind_loopback(args->bind_port, &bound[FW_LINK_SIM]);
    if (u->fd[FW_LINK_SIM] < 0) {
        return -1;
    }
    loopback(&u->peer[FW_LINK_SIM], args->peer_port);
    u->have_peer[FW_LINK_SIM] = 1;
    if (args->gcs == FW_GCS_NONE) {
        return 0;
    }
    u->fd[FW_LINK_GCS] = bind_loopback(args->gcs == FW_GCS_BIND ? args->gcs_port : 0U,
                                       &bound[FW_LINK_GCS]);
    if (u->fd[FW_LINK_GCS] < 0) {
        close(u->fd[FW_LINK_SIM]);
        return -1;
    }
    if (args->gcs == FW_GCS_PEER) {
        loopback(&u->peer[FW_LINK_GCS], args->gcs_port);
        u->have_peer[FW_LINK_GCS] = 1;
    }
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

/* Reads one datagram from link `from` and hands it to fw_link; a datagram from anyone but
 * that link's peer is foreign (a --gcs-bind link takes its peer from the datagram). */
static void receive(fw_link *link, udp_ctx *u, const fw_args *args, fw_link_id from)
{
    uint8_t buf[2048]; /* > any 8 MAVLink 2 frames; longer datagrams are truncated = malformed */
    struct sockaddr_in src;
    socklen_t slen = sizeof(src);
    uint64_t t0;
    ssize_t n = recvfrom(u->fd[from], buf, sizeof(buf), 0, (struct sockaddr *)&src, &slen);
    if (n < 0) {
        return; /* e.g. ICMP port unreachable from an earlier send: harmless */
    }
    if (from == FW_LINK_GCS && args->gcs == FW_GCS_BIND && src.sin_family == AF_INET) {
        u->peer[from] = src; /* bound to 127.0.0.1: only a local process can reach it */
        u->have_peer[from] = 1;
    }
    if (!from_peer(&src, &u->peer[from])) {
        fw_core_count(&link->core, FWC_FOREIGN);
        return;
    }
    t0 = clock_us(CLOCK_MONOTONIC);
    fw_link_on_datagram(link, from, buf, (size_t)n, t0);
    fw_link_add_busy(link, clock_us(CLOCK_MONOTONIC) - t0);
}

int main(int argc, char **argv)
{
    static fw_link link; /* static: no large object on the stack, no malloc */
    fw_args args;
    udp_ctx u;
    uint16_t port[FW_LINKS];
    struct sigaction sa;
    int rc = fw_parse_args(argc, argv, &args);
    if (rc != 0) {
        return rc > 0 ? 0 : 2;
    }
    if (open_sockets(&args, &u, port) != 0) {
        return 1;
    }
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    fw_link_init(&link, &args, clock_us(CLOCK_MONOTONIC), clock_us(CLOCK_REALTIME), udp_send, &u);
    printf("{\"event\": \"ready\", \"bind_port\": %u, \"peer_port\": %u, \"gcs_port\": %u, "
           "\"sysid\": %u, \"failsafe_ms\": %lu, \"signing\": %s}\n",
           (unsigned)port[FW_LINK_SIM], (unsigned)args.peer_port, (unsigned)port[FW_LINK_GCS],
           (unsigned)args.sysid, (unsigned long)args.failsafe_ms, args.signing ? "true" : "false");
    fflush(stdout);

    while (!g_stop) {
        struct pollfd pfd[FW_LINKS];
        uint64_t wait_us;
        int timeout_ms, i, nfds = u.fd[FW_LINK_GCS] >= 0 ? 2 : 1;
        fw_link_tick(&link, clock_us(CLOCK_MONOTONIC));
        wait_us = fw_core_wait_us(&link.core, clock_us(CLOCK_MONOTONIC));
        /* Round up, so a timer is never polled for just before it is due (a busy loop). */
        timeout_ms = (int)((wait_us + 999U) / 1000U);
        for (i = 0; i < nfds; i++) {
            pfd[i].fd = u.fd[i];
            pfd[i].events = POLLIN;
            pfd[i].revents = 0;
        }
        if (poll(pfd, (nfds_t)nfds, timeout_ms) < 0) {
            if (errno == EINTR) {
                continue;
            }
            fprintf(stderr, "quadpilot_fw: poll: %s\n", strerror(errno));
            break;
        }
        /* One datagram per link per pass, the simulator's first, timers in between. */
        for (i = 0; i < nfds; i++) {
            if (pfd[i].revents & POLLIN) {
                receive(&link, &u, &args, (fw_link_id)i);
            }
        }
    }
    print_counters(&link.core, stdout);
    for (rc = 0; rc < FW_LINKS; rc++) {
        if (u.fd[rc] >= 0) {
            close(u.fd[rc]);
        }
    }
    return 0;
}
