/* pil_stack.h - the painted, guarded stack and its high-water mark.
 *
 * The linker script (pil.ld) reserves PIL_STACK_BYTES between _sstack and _estack, at the
 * bottom of RAM. Its lowest PIL_STACK_GUARD_BYTES are an MPU no-access region: an overflow
 * faults there (MemManage, escalated to HardFault and reported) instead of running on. QEMU's
 * mps2-an386 reads the addresses below RAM as zero and ignores writes there (a reserved,
 * unimplemented region), so without the guard an overflow would go unnoticed. At start-up
 * the rest below the current stack pointer is filled with a pattern; the high-water mark is
 * how far down from _estack the pattern has been overwritten.
 */
#ifndef PIL_STACK_H
#define PIL_STACK_H

#include <stdint.h>

#define PIL_STACK_GUARD_BYTES 32u /* the MPU's smallest region */

/* Paints the stack and arms the guard (MPU region 0; the MPU is otherwise off: the default
 * memory map applies everywhere else, and in the fault handlers). */
void pil_stack_init(void);
uint32_t pil_stack_high_water_bytes(void);

#endif /* PIL_STACK_H */
