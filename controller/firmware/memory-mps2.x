/* Board mps2 (ODIN_FW_BOARD=mps2; build.rs installs this file as memory.x).
   QEMU mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7): 4 MiB of code
   memory (ZBT SSRAM1) at 0, RAM at 0x20000000.

   FLASH is the firmware proper (what the flash budget is about). The
   recorded frames and the host's expected outputs are test data, not
   firmware: they go into their own region, REPLAY, so that `llvm-size`
   reports them apart (section `.replay`) and they do not count as flash.

   KEYSTORE is the board's key store: the 32-byte record holding the run key
   (shared::serial::keystore), written by the flasher, never by the firmware
   and never over the serial line. On mps2 it is the last 4 KiB of the code
   SSRAM; `plant-sim hil --controller qemu` has QEMU's generic loader write
   it there (`-device loader,file=KEY.bin,addr=0x3ff000,force-raw=on`).
   Unwritten, QEMU's SSRAM reads all zeros: no key, every configuration is
   refused with that reason. Nothing is linked into it. */
MEMORY
{
  FLASH    : ORIGIN = 0x00000000, LENGTH = 2M
  REPLAY   : ORIGIN = 0x00200000, LENGTH = 2M - 4K
  KEYSTORE : ORIGIN = 0x003FF000, LENGTH = 4K
  RAM      : ORIGIN = 0x20000000, LENGTH = 2M
}

/* The key store's address, for the firmware (odin_fw::serial). */
_keystore = ORIGIN(KEYSTORE);

SECTIONS
{
  .replay : ALIGN(8)
  {
    KEEP(*(.replay .replay.*));
  } > REPLAY
} INSERT AFTER .rodata;
