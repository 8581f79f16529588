#include "pwm.h"

#include "board.h"
#include "regs.h"

void pwm_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOA;
    RCC_APB1ENR |= RCC_APB1ENR_TIM3;
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(3u << 12)) | (2u << 12);
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~(15u << 24)) | (2u << 24);
    /* ~1.3 kHz at 84 MHz. (In QEMU the period is 65 us at its 1 GHz, and no
     * interrupt is enabled; see timer.h for why PSC is left alone.) */
    TIM_ARR(TIM3_BASE) = 65534u;
    TIM_CCR1(TIM3_BASE) = 0u;
    TIM_CCMR1(TIM3_BASE) = (6u << 4) | (1u << 3); /* OC1M PWM mode 1, preload */
    TIM_CCER(TIM3_BASE) = 1u;                    /* CC1E, active high */
    TIM_CR1(TIM3_BASE) = TIM_CR1_ARPE | TIM_CR1_CEN;
}

void pwm_set(uint16_t duty)
{
    TIM_CCR1(TIM3_BASE) = duty;
}

uint16_t pwm_get(void)
{
    return (uint16_t)TIM_CCR1(TIM3_BASE);
}
