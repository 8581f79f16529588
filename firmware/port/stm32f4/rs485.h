/* USART1 as an RS-485 Modbus line, interrupt driven.
 *
 * Receive: the USART1 interrupt takes each byte with its microsecond time
 * stamp into a 128-entry ring (single producer, single consumer: no lock);
 * the main loop drains it into ln_node_rx_at(). TIM2 counts microseconds
 * since the last byte: a byte that arrives after t1.5 but before t3.5 (a
 * gap inside a frame, which Modbus forbids) is counted; at t3.5 TIM2's
 * update interrupt wakes the main loop, which then closes the frame at once
 * rather than at the next 1 ms tick.
 * Transmit: uart_write copies the reply and returns; TXE interrupts feed the
 * data register; DE (PA8) is raised before the first byte and dropped by the
 * transmission-complete interrupt, after the last stop bit. (The emulated
 * board sends by polling: QEMU's USART has no transmit interrupts.) */
#ifndef LN_STM32F4_RS485_H
#define LN_STM32F4_RS485_H

#include <stdbool.h>
#include <stdint.h>

#include "lampnode/error.h"

typedef struct rs485_stats {
    uint32_t rx_bytes;
    uint32_t rx_dropped;   /* ring full or hardware overrun */
    uint32_t t15_gaps;     /* inter-character gaps longer than t1.5 */
    uint32_t silences;     /* t3.5 silences seen by TIM2 */
    uint32_t tx_frames;
} rs485_stats_t;

void rs485_init(uint32_t baud);
/* Character-time thresholds in microseconds (from the baud rate in effect). */
void rs485_set_silence(uint32_t t15_us, uint32_t t35_us);
/* Take one received byte and its time stamp; false when the ring is empty. */
bool rs485_take(uint8_t *byte, uint32_t *t_us);
bool rs485_rx_pending(void);
/* Queue one frame for transmission (waits for a previous one to finish). */
ln_err_t rs485_write(const uint8_t *data, uint16_t len);
bool rs485_tx_busy(void);
const volatile rs485_stats_t *rs485_stats(void);

#endif
