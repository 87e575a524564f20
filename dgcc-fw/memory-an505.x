/* QEMU mps2-an505 (Cortex-M33, booting in the Secure state): SSRAM-0 through
   its Secure alias at 0x1000_0000 (the initial VTOR_S) as flash, SSRAM-1/2
   through their Secure alias at 0x3800_0000 as RAM. Used for the
   thumbv8m.main-none-eabihf build. */
MEMORY
{
  FLASH : ORIGIN = 0x10000000, LENGTH = 4M
  RAM   : ORIGIN = 0x38000000, LENGTH = 2M
}
