/* Starting and stopping TIM2..TIM5 as interval timers (update interrupt).
 *
 * QEMU 7.2's stm32f2xx_timer (the emulated TIM2..5) arms its alarm at
 * "now + (ARR + tick_offset)" timer ticks, where tick_offset is the absolute
 * tick count at the last CNT, PSC or EGR write (0 after reset, as QEMU's
 * virtual clock starts at 0). So on the emulated board the port never writes
 * CNT, PSC or EGR: the prescaler stays 0 (1 GHz ticks), and an ARR write
 * (re)starts the interval from now, which the emulator then repeats. On a
 * real part the counter is cleared and started the usual way. */
#ifndef LN_STM32F4_TIMER_H
#define LN_STM32F4_TIMER_H

#include <stdint.h>

#include "board.h"
#include "regs.h"

#define LN_TIMER_TICKS_PER_US (LN_TIMER_CLK_HZ / 1000000u)

/* (Re)start the interval `ticks` (timer clock ticks) from now. */
static inline void timer_start(uint32_t base, uint32_t ticks, uint32_t cr1_flags)
{
#ifdef LN_BOARD_QEMU
    TIM_CR1(base) = cr1_flags | TIM_CR1_CEN;
    TIM_ARR(base) = ticks - 1u;
#else
    TIM_CR1(base) = cr1_flags;
    TIM_ARR(base) = ticks - 1u;
    TIM_CNT(base) = 0u;
    TIM_SR(base) = 0u;
    TIM_CR1(base) = cr1_flags | TIM_CR1_CEN;
#endif
}

/* Change the interval of a running timer (from the next update on a real
 * part, with ARR preload; from now in QEMU). */
static inline void timer_retune(uint32_t base, uint32_t ticks)
{
    TIM_ARR(base) = ticks - 1u;
}

static inline void timer_stop(uint32_t base)
{
    TIM_CR1(base) = 0u;
}

static inline int timer_running(uint32_t base)
{
    return (TIM_CR1(base) & TIM_CR1_CEN) != 0u;
}

/* Enable the update interrupt; prescaler 0 (the reset value). */
static inline void timer_init(uint32_t base)
{
    TIM_DIER(base) = TIM_DIER_UIE;
}

#endif
