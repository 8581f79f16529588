/* The node's console on USART2 (PA2/PA3), one command per line, one reply
 * line, the protocol of lampnode-sim's stdin (port/host/control.h):
 *   status                  -> STATUS unit=.. level=.. duty=.. pos=a,b,c,d,e
 *                              status=0x.. faults=0x.. commit=.. requests=..
 *                              dropped=.. replies=.. ticks=.. move_ticks=..
 *                              fade_ticks=.. stack_used=.. t15_gaps=.. rx_dropped=..
 *   drop N | stall MOTOR | unstall [MOTOR] | push MOTOR STEPS | help
 * (fault injection on the emulated board only; a real board answers ERR).
 * Receive is interrupt driven into a line buffer; replies are written by
 * polling TXE from the main loop (a debug port: the 1 ms ticks catch up). */
#ifndef LN_STM32F4_CONSOLE_H
#define LN_STM32F4_CONSOLE_H

#include <stdbool.h>
#include <stdint.h>

void console_init(uint32_t baud);
/* Copy out a complete line (without its newline) if one is waiting. */
bool console_take(char *out, uint32_t len);
bool console_pending(void);

void console_puts(const char *s);
void console_putu(uint32_t v);
void console_puti(int32_t v);
void console_puthex(uint32_t v, unsigned digits);

#endif
