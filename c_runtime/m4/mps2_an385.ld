/* mps2_an385.ld - QEMU mps2-an385 (Cortex-M3, no FPU). The AN385 image has the AN386's
 * memory map (code in SSRAM1 at 0, data in SSRAM2/3 at 0x20000000), so the layout is shared:
 * link with -L c_runtime/m4. */
INCLUDE mps2_an386.ld
