#include "clock.h"

#include "board.h"
#include "regs.h"

#define RELOAD (LN_CPU_HZ / 1000u - 1u)
#define TICKS_PER_US (LN_CPU_HZ / 1000000u)

static volatile uint32_t ms_count;

#ifdef LN_BOARD_QEMU
/* QEMU 7.2's SysTick on this machine does not run at the core clock (its
 * interrupts come every 1.1 to 1.4 ms of virtual time, measured), so the
 * emulated board takes time from the emulator's virtual clock itself: TIM2's
 * counter, never written (timer.h), reads QEMU's virtual nanoseconds (its
 * 1 GHz clock, low 32 bits). SysTick only wakes the main loop and keeps the
 * 64-bit extension current (it must be read at least every 4.29 s). */
static uint32_t ns_last, ns_high;

static uint64_t virtual_ns(void)
{
    uint32_t pm = irq_save();
    uint32_t c = TIM_CNT(TIM2_BASE);
    if (c < ns_last) {
        ns_high++;
    }
    ns_last = c;
    uint64_t v = ((uint64_t)ns_high << 32) | c;
    irq_restore(pm);
    return v;
}
#endif

void SysTick_Handler(void);
void SysTick_Handler(void)
{
#ifdef LN_BOARD_QEMU
    (void)virtual_ns();
#endif
    ms_count++;
}

#ifndef LN_BOARD_QEMU
/* 8 MHz HSE -> PLL (M 8, N 336, P 2) = 168 MHz; AHB /1, APB1 /4, APB2 /2;
 * 5 flash wait states. A crystal that never starts leaves the part on its
 * 16 MHz HSI, which would make every time base wrong: stop there (the
 * independent watchdog is not yet running, so this is a visible hang). */
static void pll_init(void)
{
    RCC_CR |= RCC_CR_HSEON;
    for (uint32_t i = 0; (RCC_CR & RCC_CR_HSERDY) == 0u; i++) {
        if (i > 1000000u) {
            for (;;) {
            }
        }
    }
    RCC_PLLCFGR = 8u | (336u << 6) | (0u << 16) | (1u << 22) | (7u << 24);
    RCC_CR |= RCC_CR_PLLON;
    while ((RCC_CR & RCC_CR_PLLRDY) == 0u) {
    }
    FLASH_ACR = 5u | (1u << 8) | (1u << 9) | (1u << 10); /* latency, prefetch, caches */
    RCC_CFGR = (5u << 10) | (4u << 13) | 2u;            /* APB1 /4, APB2 /2, SW = PLL */
    while (((RCC_CFGR >> 2) & 3u) != 2u) {
    }
}
#endif

void clock_init(void)
{
#ifndef LN_BOARD_QEMU
    pll_init();
#endif
    SYST_RVR = RELOAD;
    SYST_CVR = 0u;
    SCB_SHPR3 = (SCB_SHPR3 & 0x00FFFFFFu) | ((uint32_t)(LN_PRIO_SYSTICK << 4) << 24);
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE;
}

#ifdef LN_BOARD_QEMU
uint32_t clock_millis(void)
{
    return (uint32_t)(virtual_ns() / 1000000u);
}

uint32_t clock_micros(void)
{
    return (uint32_t)(virtual_ns() / 1000u);
}
#else
uint32_t clock_millis(void)
{
    return ms_count;
}

uint32_t clock_micros(void)
{
    uint32_t ms, cv, pend;
    do {
        ms = ms_count;
        cv = SYST_CVR;
        pend = SCB_ICSR & SCB_ICSR_PENDSTSET;
    } while (ms != ms_count);
    /* Wrapped but its interrupt not yet taken (we may be a higher-priority ISR):
     * the counter restarted near RELOAD, so count that millisecond already. */
    if (pend != 0u && cv > RELOAD / 2u) {
        ms++;
    }
    return ms * 1000u + (RELOAD - cv) / TICKS_PER_US;
}
#endif
