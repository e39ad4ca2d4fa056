/* QEMU mps2-an386 (Cortex-M4F): code memory at 0, RAM at 0x20000000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 2M
  RAM   : ORIGIN = 0x20000000, LENGTH = 2M
}
