/* The platform contract: the only way the portable core touches hardware.
 *
 * In the style of nanoMODBUS, the port fills one struct of callbacks and a
 * context pointer and hands it to ln_node_init(). The core never allocates,
 * never blocks, and never calls anything not listed here.
 *
 * Threading: every callback is called from whichever context calls
 * ln_node_rx() / ln_node_poll(); the core is not re-entrant. On an MCU call
 * both from the main loop (put received bytes in a ring buffer from the UART
 * ISR with their microsecond timestamp, drain it in the main loop), or make
 * sure they never preempt each other.
 *
 * Units (integers throughout):
 *   time       micros(): free-running microseconds, wraps at 2^32 (71.6 min);
 *              millis(): free-running milliseconds, wraps at 2^32. The core
 *              only ever uses differences (unsigned subtraction), so wrap is
 *              harmless.
 *   level      0..65535 = off..full PWM duty, after the output curve.
 *   position   motor steps, signed 32-bit, in the port's raw coordinate (the
 *              core keeps its own offset set by homing).
 */
#ifndef LAMPNODE_PLATFORM_H
#define LAMPNODE_PLATFORM_H

#include <stdbool.h>
#include <stdint.h>

#include "lampnode/error.h"

typedef struct ln_platform {
    /* Passed as the first argument of every callback. */
    void *ctx;

    /* REQUIRED. Transmit len bytes (one complete response frame, CRC
     * included). May return before the bytes are on the wire (DMA/FIFO);
     * on RS-485 the port drives DE/RE around the transmission. Return LN_OK
     * or LN_ERR_IO (the core then just counts the failure). */
    ln_err_t (*uart_write)(void *ctx, const uint8_t *data, uint16_t len);

    /* REQUIRED. Millisecond tick that drives motion, fades and the
     * watchdog (ln_node_poll() runs one control step per elapsed ms). */
    uint32_t (*millis)(void *ctx);

    /* OPTIONAL. Microsecond clock used to time-stamp received bytes for the
     * 3.5-character silence rule. If NULL the core uses millis()*1000 and
     * widens the silence threshold by one millisecond to absorb the tick
     * granularity. */
    uint32_t (*micros)(void *ctx);

    /* REQUIRED. Set the lamp output, 0..65535 after the output curve. Called
     * once per control tick when the value changes. */
    void (*set_level)(void *ctx, uint16_t duty);

    /* REQUIRED. Command motor `motor` (0..LN_MOTOR_COUNT-1) to be at raw
     * position `raw_steps` by the next tick. The core calls this once per
     * tick and moves at most motor_speed/1000 + 1 steps per call, so a port
     * emits that many step pulses spread over the next millisecond (timer
     * or PWM peripheral on an MCU). */
    void (*motor_command)(void *ctx, uint8_t motor, int32_t raw_steps);

    /* REQUIRED. Measured raw position of motor `motor` (encoder, or the
     * step counter if the driver has stall-detect feedback). A measured
     * position that lags the commanded one by more than
     * LN_STALL_FOLLOW_STEPS for LN_STALL_MS is a stall. */
    int32_t (*motor_position)(void *ctx, uint8_t motor);

    /* OPTIONAL. true while the home switch of `motor` is closed. Homing
     * drives each motor towards negative positions until its switch closes
     * and then calls that point the motor's lower travel limit (*_lo).
     * NULL: positions are absolute; homing completes at once. */
    bool (*home_switch)(void *ctx, uint8_t motor);

    /* REQUIRED. Persistent storage of LN_EEPROM_IMAGE_SIZE bytes from
     * address 0. Blocking is allowed (called only at start-up and on a save
     * command). Return LN_OK or LN_ERR_IO. A never-written device reads all
     * 0xFF. */
    ln_err_t (*eeprom_read)(void *ctx, uint16_t addr, uint8_t *data, uint16_t len);
    ln_err_t (*eeprom_write)(void *ctx, uint16_t addr, const uint8_t *data, uint16_t len);

    /* OPTIONAL test/fault-injection hook, NULL in production. Called for
     * every frame with a good CRC addressed to this unit (or broadcast),
     * before it is acted on. Return false to drop it as if it had been lost
     * on the wire (not acted on, no reply, watchdog not fed). */
    bool (*accept_request)(void *ctx, const uint8_t *adu, uint16_t len);
} ln_platform_t;

#endif
