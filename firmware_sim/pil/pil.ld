/* pil.ld - the PIL firmware on QEMU mps2-an386 (Cortex-M4F): code and constants in SSRAM1 at 0
 * (the "flash"), and in SSRAM2 the stack first, then data and bss. The stack sits at the
 * bottom of RAM so an overflow runs off the RAM into unmapped memory and faults (reported)
 * instead of silently corrupting data. The stack is PIL_STACK_BYTES; the target is 1 KiB, the
 * reserve twice that so an overshoot is measured, not a crash. */
PIL_STACK_BYTES = 2048;

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(qp_reset_handler)

SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH
    .stack (NOLOAD) : {
        _sstack = .;
        . += PIL_STACK_BYTES;
        _estack = .;
    } > RAM
    .data : {
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);
    .bss (NOLOAD) : {
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM
}
