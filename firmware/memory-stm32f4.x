/* An STM32F4-class part (Cortex-M4F): 512 KiB flash, 128 KiB SRAM. Change for your board. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
