#include "rs485.h"

#include "board.h"
#include "clock.h"
#include "regs.h"
#include "timer.h"

#define RING 128u /* power of two */
#define TX_MAX 256u

static struct {
    volatile uint8_t byte[RING];
    volatile uint32_t t_us[RING];
    volatile uint32_t head; /* written by the ISR */
    volatile uint32_t tail; /* written by the main loop */
} rx;

static struct {
    uint8_t buf[TX_MAX];
    volatile uint16_t len;
    volatile uint16_t pos;
    volatile bool busy;
} tx;

static volatile rs485_stats_t stats;
static uint32_t t15, t35;
static uint32_t last_us;
static bool have_last;

static void gpio_af(uint32_t base, uint32_t pin, uint32_t af)
{
    GPIO_MODER(base) = (GPIO_MODER(base) & ~(3u << (2u * pin))) | (2u << (2u * pin));
    if (pin < 8u) {
        GPIO_AFRL(base) = (GPIO_AFRL(base) & ~(15u << (4u * pin))) | (af << (4u * pin));
    } else {
        GPIO_AFRH(base) = (GPIO_AFRH(base) & ~(15u << (4u * (pin - 8u)))) |
                          (af << (4u * (pin - 8u)));
    }
}

static void de(bool on)
{
    GPIO_BSRR(GPIOA_BASE) = on ? (1u << LN_PIN_DE) : (1u << (LN_PIN_DE + 16u));
}

void rs485_init(uint32_t baud)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOA;
    RCC_APB2ENR |= RCC_APB2ENR_USART1;
    RCC_APB1ENR |= RCC_APB1ENR_TIM2;
    de(false);
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(3u << (2u * LN_PIN_DE))) |
                             (1u << (2u * LN_PIN_DE));
    gpio_af(GPIOA_BASE, 9u, 7u);
    gpio_af(GPIOA_BASE, 10u, 7u);
    USART_BRR(USART1_BASE) = (LN_APB2_HZ + baud / 2u) / baud; /* 16x oversampling */
    USART_CR2(USART1_BASE) = 0u;                               /* 1 stop bit */
    USART_CR3(USART1_BASE) = 0u;
    USART_CR1(USART1_BASE) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;

    timer_init(TIM2_BASE); /* 32-bit, one-pulse: fires once, t3.5 after a byte */
    nvic_enable(IRQ_TIM2, LN_PRIO_SILENCE);
    nvic_enable(IRQ_USART1, LN_PRIO_USART1);
}

void rs485_set_silence(uint32_t t15_us, uint32_t t35_us)
{
    t15 = t15_us;
    t35 = t35_us;
}

static void rx_byte(uint8_t b)
{
    uint32_t now = clock_micros();
    uint32_t gap = now - last_us;
    if (have_last && gap > t15 && gap < t35) {
        stats.t15_gaps++;
    }
    last_us = now;
    have_last = true;
    timer_start(TIM2_BASE, t35 * LN_TIMER_TICKS_PER_US, TIM_CR1_OPM);
    stats.rx_bytes++;
    uint32_t h = rx.head;
    if (h - rx.tail >= RING) {
        stats.rx_dropped++;
        return;
    }
    rx.byte[h & (RING - 1u)] = b;
    rx.t_us[h & (RING - 1u)] = now;
    rx.head = h + 1u;
}

void USART1_IRQHandler(void);
void USART1_IRQHandler(void)
{
    uint32_t sr = USART_SR(USART1_BASE);
    uint32_t cr1 = USART_CR1(USART1_BASE);
    if ((sr & (USART_SR_RXNE | USART_SR_ORE)) != 0u) {
        uint8_t b = (uint8_t)USART_DR(USART1_BASE); /* also clears ORE */
        if ((sr & USART_SR_ORE) != 0u) {
            stats.rx_dropped++;
        }
        rx_byte(b);
    }
    if ((cr1 & USART_CR1_TXEIE) != 0u && (sr & USART_SR_TXE) != 0u) {
        if (tx.pos < tx.len) {
            USART_DR(USART1_BASE) = tx.buf[tx.pos++];
        } else {
            USART_CR1(USART1_BASE) = (cr1 & ~USART_CR1_TXEIE) | USART_CR1_TCIE;
        }
    } else if ((cr1 & USART_CR1_TCIE) != 0u && (sr & USART_SR_TC) != 0u) {
        USART_CR1(USART1_BASE) = cr1 & ~USART_CR1_TCIE;
        de(false);
        tx.busy = false;
    }
}

void TIM2_IRQHandler(void);
void TIM2_IRQHandler(void)
{
    TIM_SR(TIM2_BASE) = 0u;
    timer_stop(TIM2_BASE); /* (QEMU does not model one-pulse mode) */
    stats.silences++;
}

bool rs485_take(uint8_t *byte, uint32_t *t_us)
{
    uint32_t t = rx.tail;
    if (t == rx.head) {
        return false;
    }
    *byte = rx.byte[t & (RING - 1u)];
    *t_us = rx.t_us[t & (RING - 1u)];
    rx.tail = t + 1u;
    return true;
}

bool rs485_rx_pending(void)
{
    return rx.tail != rx.head;
}

bool rs485_tx_busy(void)
{
    return tx.busy;
}

ln_err_t rs485_write(const uint8_t *data, uint16_t len)
{
    if (len == 0u || len > TX_MAX) {
        return LN_ERR_IO;
    }
    /* Bounded: a previous reply of at most 256 bytes is on the wire. */
    for (uint32_t start = clock_millis(); tx.busy;) {
        if (clock_millis() - start > 500u) {
            return LN_ERR_IO;
        }
    }
    for (uint16_t i = 0; i < len; i++) {
        tx.buf[i] = data[i];
    }
    tx.len = len;
    tx.pos = 0u;
    tx.busy = true;
    de(true);
    stats.tx_frames++;
#ifdef LN_BOARD_QEMU
    /* QEMU 7.2's USART raises its interrupt for RXNE only, and transmits each
     * byte synchronously as it is written: send by polling TXE (no wait there). */
    while (tx.pos < tx.len) {
        while ((USART_SR(USART1_BASE) & USART_SR_TXE) == 0u) {
        }
        USART_DR(USART1_BASE) = tx.buf[tx.pos++];
    }
    while ((USART_SR(USART1_BASE) & USART_SR_TC) == 0u) {
    }
    de(false);
    tx.busy = false;
#else
    USART_SR(USART1_BASE) = ~USART_SR_TC;
    USART_CR1(USART1_BASE) |= USART_CR1_TXEIE;
#endif
    return LN_OK;
}

const volatile rs485_stats_t *rs485_stats(void)
{
    return &stats;
}
