/* Copied to OUT_DIR as memory.x by build.rs (not named memory.x here: the
   linker would find a memory.x in the crate root first, for every target). */
/* QEMU mps2-an385 (Cortex-M3): 4 MiB at 0x0000_0000 (used as flash, QEMU
   loads the ELF there) and 4 MiB of SRAM at 0x2000_0000. Everything in RAM
   above .data/.bss/.uninit is stack (cortex-m-rt's default _stack_end),
   painted with 0xCCCCCCCC by the `paint-stack` feature. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
