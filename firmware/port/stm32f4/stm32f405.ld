/* STM32F405 memory layout for the lamp node.
 *
 * FLASH: the program gets sectors 0 and 1 (32 KiB: the flash budget, so an
 * over-budget build fails to link); sector 2 (16 KiB at 0x08008000) holds the
 * settings image (nvstore_flash.c).
 * RAM: the program gets the first 8 KiB of SRAM1 (the RAM budget): .data,
 * .bss, then the stack up to the top of those 8 KiB (at least STACK_MIN). */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 32K
    NVDATA (r)  : ORIGIN = 0x08008000, LENGTH = 16K
    RAM (rwx)   : ORIGIN = 0x20000000, LENGTH = 8K
}

STACK_MIN = 2048;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : {
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : {
        . = ALIGN(4);
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    .bss (NOLOAD) : {
        . = ALIGN(4);
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM
    .stack (NOLOAD) : {
        . = ALIGN(8);
        _sstack = .;
        . = ORIGIN(RAM) + LENGTH(RAM);
        _estack = .;
    } > RAM
    ASSERT(_estack - _sstack >= STACK_MIN, "RAM budget: less than STACK_MIN left for the stack")
    /DISCARD/ : { *(.ARM.attributes) *(.comment) }
}
