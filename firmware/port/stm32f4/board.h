/* Board configuration of the STM32F405 lamp node.
 *
 * Two boards share every driver:
 *   LN_BOARD_QEMU   QEMU's netduinoplus2 machine (an STM32F405 with USART1..6
 *                   and TIM2..5 emulated; RCC, GPIO, IWDG and the flash
 *                   interface are unimplemented: reads 0, writes ignored).
 *                   Clocks are fixed by QEMU (core 168 MHz, timer inputs at
 *                   QEMU's 1 GHz); the motors are an emulated plant that
 *                   counts the step pulses; the EEPROM image lives in a host
 *                   file through semihosting (QEMU's flash cannot be written);
 *                   USART2 is a test console (status, fault injection).
 *   otherwise       a real STM32F405 board: 8 MHz crystal, PLL to 168 MHz,
 *                   APB1 42 MHz (timers 84 MHz), APB2 84 MHz; the EEPROM
 *                   image in flash sector 2; step counting open loop; home
 *                   switches on GPIO.
 *
 * Pins (real board; the emulator ignores them):
 *   PA9/PA10  USART1 TX/RX (AF7) to the RS-485 transceiver, PA8 its DE (and
 *             /RE, tied): high while transmitting
 *   PA2/PA3   USART2 TX/RX (AF7), the console
 *   PA6       TIM3_CH1 (AF2), the dimmer PWM
 *   PB0..PB4  STEP of motors 0..4, PB5..PB9 their DIR (high = positive)
 *   PC0..PC4  home switches of motors 0..4, active low, pulled up */
#ifndef LN_STM32F4_BOARD_H
#define LN_STM32F4_BOARD_H

#define LN_CPU_HZ 168000000u

#ifdef LN_BOARD_QEMU
#define LN_TIMER_CLK_HZ 1000000000u /* QEMU's stm32f2xx_timer input clock */
#define LN_APB2_HZ LN_CPU_HZ        /* the emulated USART ignores BRR */
#define LN_APB1_HZ LN_CPU_HZ
#define LN_QEMU_SILENCE_US 20000u /* frame-ending silence on the emulated line, main.c */
#else
#define LN_TIMER_CLK_HZ 84000000u /* APB1 timer clock (2 x 42 MHz) */
#define LN_APB2_HZ 84000000u
#define LN_APB1_HZ 42000000u
#endif

#define LN_PIN_DE 8u          /* GPIOA */
#define LN_STEP_PIN0 0u       /* GPIOB, motors 0..4 */
#define LN_DIR_PIN0 5u        /* GPIOB, motors 0..4 */
#define LN_HOME_PIN0 0u       /* GPIOC, motors 0..4 */

/* Interrupt priorities (0 = most urgent; 4 bits on the STM32F4). */
#define LN_PRIO_USART1 0u
#define LN_PRIO_STEP 1u
#define LN_PRIO_SYSTICK 2u
#define LN_PRIO_SILENCE 3u
#define LN_PRIO_CONSOLE 4u

#endif
