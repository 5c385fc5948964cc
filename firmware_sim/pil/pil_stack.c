/* pil_stack.c - stack painting and the guard region (see pil_stack.h). */
#include "pil_stack.h"

#define PIL_STACK_PAINT 0x5AC3A55Cu
#define PIL_PAINT_MARGIN_WORDS 16u /* the painter's own frame, below the caller's */

#define REG32(addr) (*(volatile uint32_t *)(addr))
#define MPU_CTRL REG32(0xE000ED94u)
#define MPU_RBAR REG32(0xE000ED9Cu)
#define MPU_RASR REG32(0xE000EDA0u)
#define MPU_RBAR_VALID_REGION0 0x10u
/* Enabled, SIZE = log2(32) - 1, AP = no access, XN. */
#define MPU_RASR_GUARD (0x1u | (4u << 1) | (1u << 28))
/* MPU on; the default memory map for privileged code outside the regions; off in the fault
 * handlers (HFNMIENA clear), so the HardFault handler may read the guard. */
#define MPU_CTRL_ENABLE_PRIVDEFENA 0x5u

extern uint32_t _sstack, _estack;

void pil_stack_init(void)
{
    uint32_t *sp;
    uint32_t *p;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (p = &_sstack + PIL_STACK_GUARD_BYTES / 4u; p < sp - PIL_PAINT_MARGIN_WORDS; p++) {
        *p = PIL_STACK_PAINT;
    }
    MPU_RBAR = (uint32_t)(uintptr_t)&_sstack | MPU_RBAR_VALID_REGION0; /* 32-byte aligned */
    MPU_RASR = MPU_RASR_GUARD;
    MPU_CTRL = MPU_CTRL_ENABLE_PRIVDEFENA;
    __asm volatile("dsb\n\tisb" ::: "memory");
}

uint32_t pil_stack_high_water_bytes(void)
{
    const uint32_t *p = &_sstack + PIL_STACK_GUARD_BYTES / 4u;
    while (p < &_estack && *p == PIL_STACK_PAINT) {
        p++;
    }
    return (uint32_t)((uintptr_t)&_estack - (uintptr_t)p);
}
