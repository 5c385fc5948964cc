/* pil_main.c - quadpilot_pil: the flight-controller firmware as a bare-metal image for the
 * mps2-an386 board (Cortex-M4F), for processor-in-the-loop flights under qemu-system-arm.
 *
 * The same fw_link/fw_core as the Linux build (policy, failsafe, signing, counters); what
 * differs is the transport (MAVLink over UART0, fw_stream.c), the clock (SysTick) and the
 * configuration, read at boot from the semihosting command line:
 *   [--sysid N] [--failsafe-ms N] [--signing-key HOST_FILE]
 * A bad command line ends the emulation with status 2 and a line on the host's console.
 * No heap, no libm, no stdio; the only statics are these and the interrupt handlers' ring.
 *
 * The fault-test build (PIL_TEST_FAULTS, `make pil-fault-test`, never the flown image) also
 * takes --test-overflow-after N: once N states were accepted, a runaway recursion overflows
 * the stack, so a test can check that the fault is reported and fails the flight.
 */
#include <string.h>

#include "fw_stream.h"
#include "pil_board.h"
#include "pil_stack.h"
#include "semihost.h"

#define PIL_CMDLINE_LEN 256
#define PIL_BYTES_PER_PASS 64U

#ifdef PIL_TEST_FAULTS
static uint32_t g_overflow_after; /* --test-overflow-after N; 0: never */

/* Recurses until the stack runs off the RAM (depth is never 0 again: the compiler cannot see
 * that, so this is neither a loop nor a warning). */
__attribute__((noinline)) static uint32_t overflow_stack(volatile uint32_t *depth)
{
    volatile uint32_t frame[8];
    frame[0] = *depth + 1U;
    *depth = frame[0];
    return *depth != 0U ? overflow_stack(depth) + frame[0] : 0U;
}
#endif

static void uart_send(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    pil_uart_write(buf, len);
}

/* Ends the emulation with status 2 and "quadpilot_pil: WHY WORD" on the host's console. */
static void fail(const char *why, const char *word)
{
    qp_semihost_write0("quadpilot_pil: ");
    qp_semihost_write0(why);
    qp_semihost_write0(word);
    qp_semihost_write0("\n");
    qp_semihost_exit(2);
}

/* String equality without strcmp. */
static int same(const char *a, const char *b)
{
    while (*a != '\0' && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

/* Strict unsigned decimal in [1, hi]. */
static uint32_t parse_uint(const char *s, uint32_t hi)
{
    uint32_t v = 0;
    const char *p;
    for (p = s; *p >= '0' && *p <= '9' && v <= hi; p++) {
        v = v * 10U + (uint32_t)(*p - '0');
    }
    if (*p != '\0' || v == 0 || v > hi) {
        fail("bad number: ", s);
    }
    return v;
}

static void read_key(const char *path, uint8_t key[FW_SIGNING_KEY_LEN])
{
    uint8_t extra;
    int h = qp_semihost_open(path, QP_SH_MODE_READ_BINARY);
    int ok = h >= 0;
    /* Exactly 32 raw bytes, as the Linux build demands. */
    if (ok) {
        ok = qp_semihost_read(h, key, FW_SIGNING_KEY_LEN) == FW_SIGNING_KEY_LEN &&
             qp_semihost_read(h, &extra, 1) == 0;
        qp_semihost_close(h);
    }
    if (!ok) {
        fail("not a 32-byte key file: ", path);
    }
}

/* The next space-separated word at *p, terminated in place; "" at the end of the line. */
static char *next_word(char **p)
{
    char *w = *p, *e;
    while (*w == ' ') {
        w++;
    }
    for (e = w; *e != '\0' && *e != ' '; e++) {
    }
    if (*e != '\0') {
        *e++ = '\0';
    }
    *p = e;
    return w;
}

/* noinline: its locals must not stay in main's frame, under every flight step. */
__attribute__((noinline)) static void parse_cmdline(char *line, fw_args *a)
{
    char *opt;
    memset(a, 0, sizeof(*a));
    a->sysid = FW_DEFAULT_SYSID;
    a->failsafe_ms = FW_DEFAULT_FAILSAFE_MS;
    (void)next_word(&line); /* the program name */
    while (*(opt = next_word(&line)) != '\0') { /* no option value holds a space */
        char *value = next_word(&line);
        if (same(opt, "--sysid")) {
            a->sysid = (uint8_t)parse_uint(value, 255U);
        } else if (same(opt, "--failsafe-ms")) {
            a->failsafe_ms = parse_uint(value, 60000U);
        } else if (same(opt, "--signing-key")) {
            read_key(value, a->signing_key);
            a->signing = 1;
#ifdef PIL_TEST_FAULTS
        } else if (same(opt, "--test-overflow-after")) {
            g_overflow_after = parse_uint(value, 1000000U);
#endif
        } else {
            fail("unknown option: ", opt);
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
    pil_stack_init();
    boot(&link, &stream);
    for (;;) {
        uint8_t b;
        unsigned n;
        uint64_t now = pil_clock_us();
        if (fw_link_tick(&link, now)) { /* the board's figures end the 1 Hz counters burst */
            fw_link_send_named_int(&link, "stack_hw", pil_stack_high_water_bytes(), now);
            fw_link_send_named_int(&link, "rx_ovr", pil_uart_overruns(), now);
        }
        /* A bounded batch, then the timers again: a flood of bytes (each may cost up to one
         * frame of re-parsing) must not hold off the failsafe and the heartbeat. */
        for (n = 0; n < PIL_BYTES_PER_PASS && pil_uart_getc(&b); n++) {
            fw_stream_feed(&stream, &link, b, pil_clock_us());
        }
#ifdef PIL_TEST_FAULTS
        if (g_overflow_after != 0U &&
            link.core.counters[FWC_STATES_ACCEPTED] >= g_overflow_after) {
            (void)overflow_stack(&g_overflow_after);
        }
#endif
        pil_board_idle();
    }
}
