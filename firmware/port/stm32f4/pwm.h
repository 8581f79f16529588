/* The dimmer output: TIM3 channel 1 (PA6), PWM mode 1, 16-bit duty.
 * ARR = 65534 so that duty 65535 (CCR1 > ARR) is fully on and 0 fully off;
 * about 1.3 kHz at the real board's 84 MHz timer clock. */
#ifndef LN_STM32F4_PWM_H
#define LN_STM32F4_PWM_H

#include <stdint.h>

void pwm_init(void);
void pwm_set(uint16_t duty);
uint16_t pwm_get(void); /* read back from the compare register */

#endif
