/* Clocks and time: PLL set-up, the 1 ms SysTick (millis) and a microsecond
 * clock derived from SysTick's down-counter (micros), both free-running and
 * wrapping at 2^32 as platform.h asks. */
#ifndef LN_STM32F4_CLOCK_H
#define LN_STM32F4_CLOCK_H

#include <stdint.h>

void clock_init(void);    /* PLL (real board), SysTick at 1 kHz */
uint32_t clock_millis(void);
uint32_t clock_micros(void); /* safe from any interrupt priority */

#endif
