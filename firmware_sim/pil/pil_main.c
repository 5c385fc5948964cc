/* pil_main.c - quadpilot_pil: the flight-controller firmware as a bare-metal image for the
 * mps2-an386 board (Cortex-M4F), for processor-in-the-loop flights under qemu-system-arm.
 *
 * The same fw_link/fw_core as the Linux build (policy, failsafe, signing, counters); what
 * differs is the transport (MAVLink over UART0, fw_stream.c), the clock (SysTick) and the
 * configuration: sysid, failsafe time and signing key from the block the host wrote into RAM
 * (pil_config.h; no command line to parse). A bad block ends the emulation with status 2 and
 * a line on the host's console. No heap, no libm, no stdio; the only statics are these and
 * the interrupt handlers' ring.
 *
 * The fault-test build (PIL_TEST_FAULTS, `make pil-fault-test`, never the flown image) also
 * honours the block's test_overflow_after N: once N states were accepted, a runaway recursion
 * overflows the stack, so a test can check that the fault is reported and fails the flight.
 */
#include <string.h>

#include "fw_stream.h"
#include "pil_board.h"
#include "pil_config.h"
#include "pil_stack.h"
#include "semihost.h"

#define PIL_BYTES_PER_PASS 64U

#ifdef PIL_TEST_FAULTS
static uint32_t g_overflow_after; /* the block's test_overflow_after; 0: never */

/* Recurses until the stack runs into its guard (depth is never 0 again: the compiler cannot see
 * that, so this is neither a loop nor a warning). Each level takes less than the 32-byte guard
 * (its push and 16 bytes), so the recursion cannot step over the guard, whatever main's frame:
 * it always stops in it, with the exception frame's push faulting too. */
__attribute__((noinline)) static uint32_t overflow_stack(volatile uint32_t *depth)
{
    volatile uint32_t frame[4];
    frame[0] = *depth + 1U;
    *depth = frame[0];
    return *depth != 0U ? overflow_stack(depth) + frame[0] : 0U;
}
#endif

/* The board has one serial link, the simulator's: a ground station is not attached here
 * (README "Routing"), so what is meant for one is not sent. */
static void uart_send(void *ctx, fw_link_id to, const uint8_t *buf, size_t len)
{
    (void)ctx;
    if (to == FW_LINK_SIM) {
        pil_uart_write(buf, len);
    }
}

/* Written by the host before start-up (pil_config.h), at the address pil.ld gives it. */
extern const volatile pil_config pil_config_block;

/* Ends the emulation with status 2 and a line on the host's console. */
static void fail(const char *why)
{
    qp_semihost_write0("quadpilot_pil: bad configuration block: ");
    qp_semihost_write0(why);
    qp_semihost_write0("\n");
    qp_semihost_exit(2);
}

/* noinline: its locals must not stay in main's frame, under every flight step. */
__attribute__((noinline)) static void read_config(fw_args *a)
{
    const volatile pil_config *c = &pil_config_block;
    unsigned i;
    if (c->magic != PIL_CONFIG_MAGIC) {
        fail("none written");
    }
    if (c->sysid == 0U || c->failsafe_ms == 0U || c->failsafe_ms > 60000U || c->signing > 1U ||
        c->reserved[0] != 0U || c->reserved[1] != 0U) {
        fail("a field out of range");
    }
    memset(a, 0, sizeof(*a));
    a->sysid = c->sysid;
    a->failsafe_ms = c->failsafe_ms;
    a->signing = c->signing;
    for (i = 0; i < FW_SIGNING_KEY_LEN; i++) {
        a->signing_key[i] = c->signing_key[i];
    }
#ifdef PIL_TEST_FAULTS
    g_overflow_after = c->test_overflow_after;
#endif
}

/* Configuration and start-up, noinline so that its locals (the parsed arguments) are gone
 * from the stack before the first flight step: main's frame stays under every step. */
__attribute__((noinline)) static void boot(fw_link *link, fw_stream *stream)
{
    fw_args args;
    read_config(&args);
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
        size_t n;
        uint64_t now = pil_clock_us();
        if (fw_link_tick(&link, now)) { /* the board's figures end the 1 Hz counters burst */
            fw_link_send_named_int(&link, "stack_hw", pil_stack_high_water_bytes(), now);
            fw_link_send_named_int(&link, "rx_ovr", pil_uart_overruns(), now);
        }
        /* A bounded batch, then the timers again: a flood of bytes (each may cost up to one
         * frame of re-parsing) must not hold off the failsafe and the heartbeat. One clock
         * reading for the batch (the bytes arrived together), not one per byte. The ring's
         * bytes go straight into the stream's buffer. */
        n = pil_uart_read(fw_stream_space(&stream, PIL_BYTES_PER_PASS), PIL_BYTES_PER_PASS);
        if (n > 0U) {
            fw_stream_take(&stream, &link, n, pil_clock_us());
            fw_link_add_busy(&link, pil_clock_us() - now);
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
