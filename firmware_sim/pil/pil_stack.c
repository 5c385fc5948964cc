/* pil_stack.c - stack painting (see pil_stack.h). */
#include "pil_stack.h"

#define PIL_STACK_PAINT 0x5AC3A55Cu
#define PIL_PAINT_MARGIN_WORDS 16u /* the painter's own frame, below the caller's */

extern uint32_t _sstack, _estack;

void pil_stack_paint(void)
{
    uint32_t *sp;
    uint32_t *p;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (p = &_sstack; p < sp - PIL_PAINT_MARGIN_WORDS; p++) {
        *p = PIL_STACK_PAINT;
    }
}

uint32_t pil_stack_high_water_bytes(void)
{
    const uint32_t *p = &_sstack;
    while (p < &_estack && *p == PIL_STACK_PAINT) {
        p++;
    }
    return (uint32_t)((uintptr_t)&_estack - (uintptr_t)p);
}
