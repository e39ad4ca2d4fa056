/* QEMU mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7): 4 MiB of code
   memory (ZBT SSRAM1) at 0, RAM at 0x20000000.

   FLASH is the firmware proper (what the flash budget is about). The
   recorded frames and the host's expected outputs are test data, not
   firmware: they go into their own region, REPLAY, so that `llvm-size`
   reports them apart (section `.replay`) and they do not count as flash. */
MEMORY
{
  FLASH  : ORIGIN = 0x00000000, LENGTH = 2M
  REPLAY : ORIGIN = 0x00200000, LENGTH = 2M
  RAM    : ORIGIN = 0x20000000, LENGTH = 2M
}

SECTIONS
{
  .replay : ALIGN(8)
  {
    KEEP(*(.replay .replay.*));
  } > REPLAY
} INSERT AFTER .rodata;
