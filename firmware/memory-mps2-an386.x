/* QEMU's MPS2-AN386 board (Cortex-M4F, `qemu-system-arm -M mps2-an386`): code in the 4 MiB
   ZBT SSRAM1 at 0x0000_0000 (the vector table is read from there at reset), data in the 4 MiB
   SSRAM2/3 at 0x2000_0000. Selected by build.rs with the `mps2-an386` feature. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
