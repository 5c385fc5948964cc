/* startup.c - minimal Cortex-M4F start-up: vector table, .data/.bss set-up, FPU enabled
 * (CP10/CP11 full access) with FPSCR cleared (round to nearest, no flush-to-zero, no default
 * NaN: the IEEE behaviour the bit-exactness tests assume), then main() and a semihosting exit. */
#include <stdint.h>

#include "semihost.h"

#define QP_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define QP_CPACR_CP10_CP11_FULL (0xFu << 20)

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void qp_reset_handler(void);
void qp_fault_handler(void);
void qp_systick_handler(void);
void qp_uart0_rx_handler(void);

/* Faults and interrupts a program does not handle end the emulation as a failure. Each handler
 * is weak: a program that takes the interrupt (the PIL firmware's SysTick and UART) or reports
 * faults itself defines its own. */
static void qp_unhandled(void)
{
    qp_semihost_exit(1);
}
void qp_fault_handler(void) __attribute__((weak, alias("qp_unhandled")));
void qp_systick_handler(void) __attribute__((weak, alias("qp_unhandled")));
void qp_uart0_rx_handler(void) __attribute__((weak, alias("qp_unhandled")));

/* Cortex-M vector table: initial stack, 15 system exceptions, then the mps2-an386 external
 * interrupts used here (IRQ 0 = UART0 receive). */
__attribute__((section(".vectors"), used)) static const uintptr_t qp_vectors[17] = {
    (uintptr_t)&_estack,           (uintptr_t)qp_reset_handler, (uintptr_t)qp_fault_handler,
    (uintptr_t)qp_fault_handler,   (uintptr_t)qp_fault_handler, (uintptr_t)qp_fault_handler,
    (uintptr_t)qp_fault_handler,   0u, 0u, 0u, 0u,
    (uintptr_t)qp_fault_handler,   (uintptr_t)qp_fault_handler, 0u,
    (uintptr_t)qp_fault_handler,   (uintptr_t)qp_systick_handler,
    (uintptr_t)qp_uart0_rx_handler};

void qp_reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    QP_CPACR |= QP_CPACR_CP10_CP11_FULL;
    __asm volatile("dsb\n\tisb" ::: "memory");
    __asm volatile("vmsr fpscr, %0" ::"r"(0u));
    qp_semihost_exit(main());
}
