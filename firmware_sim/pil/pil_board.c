/* pil_board.c - registers of the mps2-an386 board as QEMU models them (see pil_board.h). */
#include "pil_board.h"

#include <string.h>

#include "pil_stack.h"
#include "semihost.h"

#define REG32(addr) (*(volatile uint32_t *)(addr))

#define SYST_CSR REG32(0xE000E010u)
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define SYST_CSR_ENABLE_TICKINT_CPUCLK 0x7u
#define PIL_CPU_HZ 25000000u /* mps2-an386 SYSCLK */
#define PIL_TICK_HZ 1000u

#define NVIC_ISER0 REG32(0xE000E100u)
#define FPU_FPCCR REG32(0xE000EF34u)
#define FPCCR_ASPEN_LSPEN 0xC0000000u
#define SCB_CFSR REG32(0xE000ED28u)
#define SCB_HFSR REG32(0xE000ED2Cu)
#define SCB_BFAR REG32(0xE000ED38u)

#define UART0 0x40004000u
#define UART_DATA REG32(UART0 + 0x00u)
#define UART_STATE REG32(UART0 + 0x04u)
#define UART_CTRL REG32(UART0 + 0x08u)
#define UART_INTSTATUS REG32(UART0 + 0x0Cu)
#define UART_BAUDDIV REG32(UART0 + 0x10u)
#define UART_STATE_TXFULL 0x1u
#define UART_STATE_RXFULL 0x2u
#define UART_CTRL_TX_RX_RXINT 0xBu /* TX enable, RX enable, RX interrupt enable */
#define UART_INT_RX 0x2u
#define UART_BAUDDIV_MIN 16u /* the fastest rate the UART allows: 25 MHz / 16 */
#define UART0_RX_IRQ 0u

/* Written by the interrupt handlers, read by the main loop: the one place with shared state,
 * single producer and single consumer, so the indices need no lock. The ring's bytes are not
 * volatile (the main loop copies them with memcpy): a compiler barrier orders them before the
 * index that publishes them (the Cortex-M4 itself does not reorder what its own interrupt
 * handler sees). */
#define RX_RING 1024u /* > three whole steps (target + state, signed: about 330 bytes each) */
#define COMPILER_BARRIER() __asm volatile("" ::: "memory")
static volatile uint32_t g_ticks;
static uint8_t g_rx[RX_RING];
static volatile uint32_t g_rx_head, g_rx_tail, g_rx_overruns;

void qp_systick_handler(void)
{
    g_ticks = g_ticks + 1u;
}

/* Drains the UART into the ring: each pass fills the free run from the head (up to the ring's
 * end or the tail) with nothing but the UART check in the loop; a byte with no room left is
 * counted and lost. The main loop does not run while this does: the tail is read once and the
 * head published once, after the bytes. */
void qp_uart0_rx_handler(void)
{
    const uint32_t tail = g_rx_tail;
    uint32_t head = g_rx_head;
    /* Acknowledge first, then drain: QEMU raises the interrupt only when a byte arrives, and
     * stops delivering while RXFULL is set, so a byte that lands between the last read and a
     * late acknowledge would be stranded with no interrupt to fetch it (a deadlocked link). */
    UART_INTSTATUS = UART_INT_RX;
    while (UART_STATE & UART_STATE_RXFULL) {
        uint8_t *const from = &g_rx[head % RX_RING];
        uint8_t *p = from;
        const uint32_t room = tail + RX_RING - head, to_end = RX_RING - head % RX_RING;
        uint8_t *const end = from + (room < to_end ? room : to_end);
        if (room == 0u) {
            (void)UART_DATA;
            g_rx_overruns = g_rx_overruns + 1u;
            continue;
        }
        while (p != end && (UART_STATE & UART_STATE_RXFULL)) {
            *p++ = (uint8_t)UART_DATA;
        }
        head += (uint32_t)(p - from);
    }
    COMPILER_BARRIER();
    g_rx_head = head;
}

/* Called by the fault entry below with the faulting pc and lr (0 when the exception frame could
 * not be pushed: a stack overflow). Reports on the host's console, one line:
 *   PIL HARDFAULT pc lr cfsr hfsr bfar: 0000abcd 00001234 00000092 40000000 00000000
 * and ends the emulation with a failure status. */
void pil_fault_report(uint32_t pc, uint32_t lr);
void pil_fault_report(uint32_t pc, uint32_t lr)
{
    const uint32_t values[5] = {pc, lr, SCB_CFSR, SCB_HFSR, SCB_BFAR};
    char text[5 * 9 + 2];
    char *p = text;
    int i, shift;
    for (i = 0; i < 5; i++) {
        *p++ = ' ';
        for (shift = 28; shift >= 0; shift -= 4) {
            *p++ = "0123456789abcdef"[(values[i] >> shift) & 0xFu];
        }
    }
    p[0] = '\n';
    p[1] = '\0';
    qp_semihost_write0("PIL HARDFAULT pc lr cfsr hfsr bfar:");
    qp_semihost_write0(text);
    qp_semihost_exit(1);
}

/* Every fault vector. The frame (r0-r3, r12, lr, pc, xpsr) is on the stack the fault pushed it
 * on (MSP or PSP). After a stack overflow that stack pointer is in the guard region (see
 * pil_stack.h) and the frame was not pushed, so the frame is read only when it lies above the
 * guard; the report runs on the top of the stack (the flight is over: nothing there is needed
 * any more). */
__attribute__((naked)) void qp_fault_handler(void)
{
    __asm volatile("tst lr, #4\n\t"
                   "ite eq\n\t"
                   "mrseq r2, msp\n\t"
                   "mrsne r2, psp\n\t"
                   "movs r0, #0\n\t"
                   "movs r1, #0\n\t"
                   "ldr r3, =_sstack + %c0\n\t"
                   "cmp r2, r3\n\t"
                   "it hs\n\t"
                   "ldrdhs r1, r0, [r2, #20]\n\t" /* lr, pc */
                   "ldr r3, =_estack\n\t"
                   "mov sp, r3\n\t"
                   "b pil_fault_report\n\t" ::"i"(PIL_STACK_GUARD_BYTES));
}

void pil_board_init(void)
{
    /* No FPU context on exception entry: the handlers here are integer-only (the build checks
     * their code for VFP instructions), and the 8-word frame instead of the 26-word one keeps
     * 72 bytes off a 1 KiB stack when an interrupt lands in the middle of the policy. */
    FPU_FPCCR &= ~FPCCR_ASPEN_LSPEN;
    SYST_RVR = PIL_CPU_HZ / PIL_TICK_HZ - 1u;
    SYST_CVR = 0u;
    SYST_CSR = SYST_CSR_ENABLE_TICKINT_CPUCLK;
    UART_BAUDDIV = UART_BAUDDIV_MIN;
    UART_CTRL = UART_CTRL_TX_RX_RXINT;
    NVIC_ISER0 = 1u << UART0_RX_IRQ;
}

uint64_t pil_clock_us(void)
{
    return (uint64_t)g_ticks * (1000000u / PIL_TICK_HZ); /* a 32-bit read is atomic */
}

size_t pil_uart_read(uint8_t *dst, size_t max)
{
    const uint32_t tail = g_rx_tail;
    const uint32_t at = tail % RX_RING;
    size_t n = g_rx_head - tail, first;
    if (n > max) {
        n = max;
    }
    first = n < RX_RING - at ? n : RX_RING - at; /* up to the ring's end, then from its start */
    COMPILER_BARRIER(); /* the bytes are read after the head that published them */
    memcpy(dst, &g_rx[at], first);
    memcpy(dst + first, g_rx, n - first);
    COMPILER_BARRIER(); /* and before the tail that frees their room */
    g_rx_tail = tail + (uint32_t)n;
    return n;
}

void pil_uart_write(const uint8_t *buf, size_t len)
{
    size_t i;
    for (i = 0; i < len; i++) {
        while (UART_STATE & UART_STATE_TXFULL) {
        }
        UART_DATA = buf[i];
    }
}

uint32_t pil_uart_overruns(void)
{
    return g_rx_overruns;
}

void pil_board_idle(void)
{
    /* Interrupts masked between the check and WFI, so a byte arriving in between still wakes
     * it (a pending interrupt ends WFI even while masked); it is taken after cpsie. */
    __asm volatile("cpsid i" ::: "memory");
    if (g_rx_tail == g_rx_head) {
        __asm volatile("wfi" ::: "memory");
    }
    __asm volatile("cpsie i" ::: "memory");
}
