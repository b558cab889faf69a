/* QEMU mps2-an386 (Cortex-M4F): ZBT SSRAM1 holds the code at 0, SSRAM2/3 the data. The lengths
   are those of the STM32G474RE so that a build that links here also fits the real part. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 96K
}
