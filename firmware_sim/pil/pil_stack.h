/* pil_stack.h - the painted stack and its high-water mark.
 *
 * The linker script (pil.ld) reserves PIL_STACK_BYTES between _sstack and _estack. At start-up
 * everything below the current stack pointer is filled with a pattern; the high-water mark is
 * how far down from _estack the pattern has been overwritten.
 */
#ifndef PIL_STACK_H
#define PIL_STACK_H

#include <stdint.h>

void pil_stack_paint(void);
uint32_t pil_stack_high_water_bytes(void);

#endif /* PIL_STACK_H */
