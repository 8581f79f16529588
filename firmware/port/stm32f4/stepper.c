#include "stepper.h"

#include "board.h"
#include "regs.h"
#include "timer.h"

#define MAX_SLOT_HZ 100000u /* 100 k steps/s per motor at most */

typedef struct {
    volatile int32_t cmd;   /* commanded raw position */
    volatile int32_t pos;   /* pulses emitted (signed count) */
    volatile int32_t plant; /* emulated motor: where it really is */
    volatile bool stalled;
    uint32_t acc;
    uint32_t n;  /* pending at plan time */
    int32_t dir; /* +1 / -1 */
} motor_t;

static motor_t motors[STEPPER_MOTORS];
static volatile uint32_t nmax;
static volatile bool pulse_high;
static volatile uint32_t slots_done, slots_needed;

/* Where the motor is as the step generator sees it: the emulated board's
 * plant stands for an encoder (closed loop: steps lost while stalled or
 * pushed are made up); a real board without encoders counts its pulses. */
static int32_t feedback(const motor_t *mo)
{
#ifdef LN_BOARD_QEMU
    return mo->plant;
#else
    return mo->pos;
#endif
}

void stepper_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOB | RCC_AHB1ENR_GPIOC;
    RCC_APB1ENR |= RCC_APB1ENR_TIM5;
    uint32_t moder = GPIO_MODER(GPIOB_BASE);
    for (uint32_t p = 0; p < 10u; p++) { /* PB0..PB9 outputs */
        moder = (moder & ~(3u << (2u * p))) | (1u << (2u * p));
    }
    GPIO_MODER(GPIOB_BASE) = moder;
    uint32_t pupd = GPIO_PUPDR(GPIOC_BASE);
    for (uint32_t p = 0; p < STEPPER_MOTORS; p++) { /* PC0..PC4 inputs, pulled up */
        GPIO_MODER(GPIOC_BASE) &= ~(3u << (2u * (LN_HOME_PIN0 + p)));
        pupd = (pupd & ~(3u << (2u * (LN_HOME_PIN0 + p)))) | (1u << (2u * (LN_HOME_PIN0 + p)));
    }
    GPIO_PUPDR(GPIOC_BASE) = pupd;
    timer_init(TIM5_BASE);
    nvic_enable(IRQ_TIM5, LN_PRIO_STEP);
}

static uint32_t absdiff(int32_t a, int32_t b)
{
    return a > b ? (uint32_t)(a - b) : (uint32_t)(b - a);
}

/* Called with TIM5's interrupt masked. */
static void plan(void)
{
    uint32_t most = 0;
    uint32_t dirs = 0;
    for (uint32_t m = 0; m < STEPPER_MOTORS; m++) {
        motor_t *mo = &motors[m];
        int32_t at = feedback(mo);
        mo->n = absdiff(mo->cmd, at);
        mo->dir = mo->cmd >= at ? 1 : -1;
        dirs |= (mo->dir > 0 ? 1u : 0x10000u) << (LN_DIR_PIN0 + m);
        if (mo->n > most) {
            most = mo->n;
        }
    }
    GPIO_BSRR(GPIOB_BASE) = dirs; /* DIR settles before the next STEP edge */
    nmax = most;
    slots_done = 0u;
    slots_needed = most;
    if (most == 0u) {
        timer_stop(TIM5_BASE);
        return;
    }
    uint32_t slot_hz = 1000u * most + 1000u; /* + one slot to end the last pulse */
    if (slot_hz > MAX_SLOT_HZ) {
        slot_hz = MAX_SLOT_HZ;
    }
    uint32_t ticks = LN_TIMER_CLK_HZ / slot_hz;
    if (!timer_running(TIM5_BASE)) {
        timer_start(TIM5_BASE, ticks, TIM_CR1_ARPE);
    } else {
        timer_retune(TIM5_BASE, ticks);
    }
}

void stepper_command(uint8_t motor, int32_t raw)
{
    if (motor >= STEPPER_MOTORS) {
        return;
    }
    uint32_t pm = irq_save();
    motors[motor].cmd = raw;
    plan();
    irq_restore(pm);
}

void TIM5_IRQHandler(void);
void TIM5_IRQHandler(void)
{
    TIM_SR(TIM5_BASE) = 0u;
    GPIO_BSRR(GPIOB_BASE) = 0x1Fu << (LN_STEP_PIN0 + 16u); /* end the last slot's pulses */
    uint32_t set = 0;
    bool pending = false;
    slots_done++;
    for (uint32_t m = 0; m < STEPPER_MOTORS; m++) {
        motor_t *mo = &motors[m];
        if (feedback(mo) == mo->cmd) {
            continue;
        }
        mo->acc += mo->n;
        if (mo->acc >= nmax) {
            mo->acc -= nmax;
            mo->pos += mo->dir;
            if (!mo->stalled) {
                mo->plant += mo->dir;
            }
            set |= 1u << (LN_STEP_PIN0 + m);
        }
        pending |= feedback(mo) != mo->cmd;
    }
    GPIO_BSRR(GPIOB_BASE) = set;
    pulse_high = set != 0u;
    if (!pending && !pulse_high) {
        timer_stop(TIM5_BASE); /* all there: no interrupts until the next command */
    }
}

bool stepper_busy(void)
{
    return slots_done < slots_needed;
}

#ifdef LN_BOARD_QEMU
int32_t stepper_position(uint8_t motor)
{
    return motor < STEPPER_MOTORS ? feedback(&motors[motor]) : 0;
}

bool stepper_home(uint8_t motor)
{
    return motor < STEPPER_MOTORS && motors[motor].plant <= 0;
}

void stepper_set_stalled(uint8_t motor, bool stalled)
{
    if (motor < STEPPER_MOTORS) {
        motors[motor].stalled = stalled;
    }
}

void stepper_push(uint8_t motor, int32_t steps)
{
    if (motor < STEPPER_MOTORS) {
        uint32_t pm = irq_save();
        motors[motor].plant += steps;
        irq_restore(pm);
    }
}
#else
int32_t stepper_position(uint8_t motor)
{
    return motor < STEPPER_MOTORS ? feedback(&motors[motor]) : 0;
}

bool stepper_home(uint8_t motor)
{
    return motor < STEPPER_MOTORS &&
           (GPIO_IDR(GPIOC_BASE) & (1u << (LN_HOME_PIN0 + motor))) == 0u;
}

void stepper_set_stalled(uint8_t motor, bool stalled)
{
    (void)motor;
    (void)stalled;
}

void stepper_push(uint8_t motor, int32_t steps)
{
    (void)motor;
    (void)steps;
}
#endif
