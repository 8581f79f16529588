#include "console.h"

#include <stddef.h>

#include "board.h"
#include "regs.h"

#define LINE_MAX 96u

static char line[LINE_MAX];
static volatile uint32_t line_len;
static volatile bool line_ready;

void console_init(uint32_t baud)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOA;
    RCC_APB1ENR |= RCC_APB1ENR_USART2;
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 4)) | (0xAu << 4);
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~(0xFFu << 8)) | (0x77u << 8);
    USART_BRR(USART2_BASE) = (LN_APB1_HZ + baud / 2u) / baud;
    USART_CR1(USART2_BASE) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    nvic_enable(IRQ_USART2, LN_PRIO_CONSOLE);
}

void USART2_IRQHandler(void);
void USART2_IRQHandler(void)
{
    uint32_t sr = USART_SR(USART2_BASE);
    if ((sr & (USART_SR_RXNE | USART_SR_ORE)) == 0u) {
        return;
    }
    char c = (char)USART_DR(USART2_BASE);
    if (line_ready) {
        return; /* one line at a time: the controller waits for each reply */
    }
    if (c == '\n') {
        line[line_len] = '\0';
        line_ready = true;
    } else if (c != '\r' && line_len + 1u < LINE_MAX) {
        line[line_len++] = c;
    }
}

bool console_pending(void)
{
    return line_ready;
}

bool console_take(char *out, uint32_t len)
{
    if (!line_ready || len == 0u) {
        return false;
    }
    uint32_t i = 0;
    for (; i + 1u < len && line[i] != '\0'; i++) {
        out[i] = line[i];
    }
    out[i] = '\0';
    line_len = 0u;
    line_ready = false; /* the next line may come in while this one is answered */
    return true;
}

static void putc_(char c)
{
    while ((USART_SR(USART2_BASE) & USART_SR_TXE) == 0u) {
    }
    USART_DR(USART2_BASE) = (uint8_t)c;
}

void console_puts(const char *s)
{
    while (*s != '\0') {
        putc_(*s++);
    }
}

void console_putu(uint32_t v)
{
    char buf[11];
    unsigned n = 0;
    do {
        buf[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    while (n > 0u) {
        putc_(buf[--n]);
    }
}

void console_puti(int32_t v)
{
    if (v < 0) {
        putc_('-');
        console_putu(0u - (uint32_t)v);
    } else {
        console_putu((uint32_t)v);
    }
}

void console_puthex(uint32_t v, unsigned digits)
{
    console_puts("0x");
    while (digits-- > 0u) {
        putc_("0123456789abcdef"[(v >> (4u * digits)) & 15u]);
    }
}
