/* pil_main.c - quadpilot_pil: the flight-controller firmware as a bare-metal image for the
 * mps2-an386 board (Cortex-M4F), for processor-in-the-loop flights under qemu-system-arm.
 *
 * The same fw_link/fw_core as the Linux build (policy, failsafe, signing, counters); what
 * differs is the transport (MAVLink over UART0, fw_stream.c), the clock (SysTick) and the
 * configuration, read at boot from the semihosting command line:
 *   [--sysid N] [--failsafe-ms N] [--signing-key HOST_FILE]
 * A bad command line ends the emulation with status 2 and a line on the host's console.
 * No heap, no libm, no stdio; the only statics are these and the interrupt handlers' ring.
 */
#include <string.h>

#include "fw_stream.h"
#include "pil_board.h"
#include "pil_stack.h"
#include "semihost.h"

#define PIL_CMDLINE_LEN 256
#define PIL_REPORT_PERIOD_US 1000000ULL
#define PIL_BYTES_PER_PASS 64U /* board figures, with fw_core's 1 Hz counters */

static void uart_send(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    pil_uart_write(buf, len);
}

static void fail(const char *why)
{
    qp_semihost_write0("quadpilot_pil: ");
    qp_semihost_write0(why);
    qp_semihost_write0("\n");
    qp_semihost_exit(2);
}

/* String equality without strcmp (700 bytes of newlib for a few option names). */
static int same(const char *a, const char *b)
{
    while (*a != '\0' && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

/* Strict unsigned decimal in [lo, hi]. */
static unsigned long parse_uint(const char *s, unsigned long lo, unsigned long hi)
{
    unsigned long v = 0;
    if (*s == '\0') {
        fail("expected a number");
    }
    for (; *s != '\0'; s++) {
        if (*s < '0' || *s > '9' || v > hi) {
            fail("expected a number in range");
        }
        v = v * 10UL + (unsigned long)(*s - '0');
    }
    if (v < lo || v > hi) {
        fail("number out of range");
    }
    return v;
}

static void read_key(const char *path, uint8_t key[FW_SIGNING_KEY_LEN])
{
    uint8_t extra;
    int h = qp_semihost_open(path, QP_SH_MODE_READ_BINARY);
    int ok;
    if (h < 0) {
        fail("cannot open the signing key");
    }
    /* Exactly 32 raw bytes, as the Linux build demands. */
    ok = qp_semihost_read(h, key, FW_SIGNING_KEY_LEN) == FW_SIGNING_KEY_LEN &&
         qp_semihost_read(h, &extra, 1) == 0;
    qp_semihost_close(h);
    if (!ok) {
        fail("the signing key must hold exactly 32 raw bytes");
    }
}

/* noinline: its locals must not stay in main's frame, under every flight step. */
__attribute__((noinline)) static void parse_cmdline(char *line, fw_args *a)
{
    char *tok[16];
    int n = 0, i;
    char *p = line;
    memset(a, 0, sizeof(*a));
    a->sysid = FW_DEFAULT_SYSID;
    a->failsafe_ms = FW_DEFAULT_FAILSAFE_MS;
    while (*p != '\0' && n < 16) { /* split on spaces: no option value holds one */
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p != '\0') {
            tok[n++] = p;
        }
        while (*p != '\0' && *p != ' ') {
            p++;
        }
    }
    for (i = 1; i < n; i += 2) { /* tok[0] is the program name */
        if (i + 1 >= n) {
            fail("an option has no value");
        } else if (same(tok[i], "--sysid")) {
            a->sysid = (uint8_t)parse_uint(tok[i + 1], 1UL, 255UL);
        } else if (same(tok[i], "--failsafe-ms")) {
            a->failsafe_ms = (uint32_t)parse_uint(tok[i + 1], 1UL, 60000UL);
        } else if (same(tok[i], "--signing-key")) {
            read_key(tok[i + 1], a->signing_key);
            a->signing = 1;
        } else {
            fail("unknown option");
        }
    }
}

/* Configuration and start-up, noinline so that its locals (the parsed arguments) are gone
 * from the stack before the first flight step: main's frame stays under every step. */
__attribute__((noinline)) static void boot(fw_link *link, fw_stream *stream)
{
    static char cmdline[PIL_CMDLINE_LEN];
    fw_args args;
    if (qp_semihost_cmdline(cmdline, sizeof(cmdline)) != 0) {
        cmdline[0] = '\0';
    }
    parse_cmdline(cmdline, &args);
    pil_board_init();
    fw_link_init(link, &args, pil_clock_us(), (uint64_t)qp_semihost_time() * 1000000ULL,
                 uart_send, NULL);
    fw_stream_init(stream, link);
}

int main(void)
{
    static fw_link link; /* static: large, and no heap */
    static fw_stream stream;
    uint64_t next_report;
    pil_stack_paint();
    boot(&link, &stream);
    next_report = pil_clock_us() + PIL_REPORT_PERIOD_US;
    for (;;) {
        uint8_t b;
        unsigned n;
        uint64_t now = pil_clock_us();
        fw_link_tick(&link, now);
        if (now >= next_report) {
            fw_link_send_named_int(&link, "stack_hw", pil_stack_high_water_bytes(), now);
            fw_link_send_named_int(&link, "rx_ovr", pil_uart_overruns(), now);
            next_report = now + PIL_REPORT_PERIOD_US;
        }
        /* A bounded batch, then the timers again: a flood of bytes (each may cost up to one
         * frame of re-parsing) must not hold off the failsafe and the heartbeat. */
        for (n = 0; n < PIL_BYTES_PER_PASS && pil_uart_getc(&b); n++) {
            fw_stream_feed(&stream, &link, b, pil_clock_us());
        }
        pil_board_idle();
    }
}
