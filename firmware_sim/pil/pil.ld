/* pil.ld - the PIL firmware on QEMU mps2-an386 (Cortex-M4F): code and constants in SSRAM1 at 0
 * (the "flash"), and in SSRAM2 the stack first, then data and bss. The stack sits at the
 * bottom of RAM, its lowest 32 bytes an MPU guard (pil_stack.h), so an overflow faults
 * (reported) instead of silently corrupting data. The stack is PIL_STACK_BYTES; the target is
 * 1 KiB, the reserve twice that so an overshoot is measured, not a crash. The configuration
 * block (pil_config.h, PIL_CONFIG_BYTES) is the last bytes of RAM, in no section: the host
 * writes it there, and nothing in the image loads or clears it. */
PIL_STACK_BYTES = 2048;
PIL_CONFIG_BYTES = 64;
pil_config_block = 0x203FFFC0; /* ORIGIN(RAM) + LENGTH(RAM) - PIL_CONFIG_BYTES */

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
    ASSERT(_ebss <= pil_config_block, "RAM runs into the configuration block")
    ASSERT(pil_config_block == ORIGIN(RAM) + LENGTH(RAM) - PIL_CONFIG_BYTES, "pil_config_block")
}
