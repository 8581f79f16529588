/* The lamp node on an STM32F405: the platform callbacks and the main loop.
 * See ../../README.md (the MCU port) and board.h for the hardware. */
#include "board.h"
#include "clock.h"
#include "console.h"
#include "iwdg.h"
#include "nvstore.h"
#include "port.h"
#include "pwm.h"
#include "regs.h"
#include "rs485.h"
#include "stepper.h"

port_state_t port;

static ln_err_t p_uart_write(void *ctx, const uint8_t *data, uint16_t len)
{
    (void)ctx;
    return rs485_write(data, len);
}

/* The node's millisecond clock is loop time: the main loop advances it by the
 * clock's elapsed milliseconds, at most LOOP_STEP_MS per pass, and only once
 * the step pulses of the last commands are out. A loop that was held up (a
 * 500 ms flash erase; on the emulated board, QEMU descheduled by a busy host,
 * after which its virtual clock jumps) so resumes where it was, rather than
 * running the missed ticks in a burst that would command the motors ahead of
 * their pulses and latch false stall faults. On a real board the pulses of a
 * tick are out within that millisecond, so loop time is the clock. */
#define LOOP_STEP_MS 4u
static uint32_t loop_ms, clock_last;

/* Milliseconds of loop time due now (0..LOOP_STEP_MS). */
static uint32_t loop_time_due(void)
{
    uint32_t now = clock_millis();
    uint32_t d = now - clock_last;
    if (d == 0u || stepper_busy()) {
        return 0u;
    }
    clock_last = now;
    return d < LOOP_STEP_MS ? d : LOOP_STEP_MS;
}

static uint32_t p_millis(void *ctx)
{
    (void)ctx;
    return loop_ms;
}

static uint32_t p_micros(void *ctx)
{
    (void)ctx;
    return clock_micros();
}

static void p_set_level(void *ctx, uint16_t duty)
{
    (void)ctx;
    pwm_set(duty);
}

static void p_motor_command(void *ctx, uint8_t motor, int32_t raw)
{
    (void)ctx;
    stepper_command(motor, raw);
}

static int32_t p_motor_position(void *ctx, uint8_t motor)
{
    (void)ctx;
    return stepper_position(motor);
}

static bool p_home_switch(void *ctx, uint8_t motor)
{
    (void)ctx;
    return stepper_home(motor);
}

static ln_err_t p_eeprom_read(void *ctx, uint16_t addr, uint8_t *data, uint16_t len)
{
    (void)ctx;
    return nv_read(addr, data, len);
}

static ln_err_t p_eeprom_write(void *ctx, uint16_t addr, const uint8_t *data, uint16_t len)
{
    (void)ctx;
    return nv_write(addr, data, len);
}

/* Counts requests; the emulated board can drop every Nth (fault injection). */
static bool p_accept(void *ctx, const uint8_t *adu, uint16_t len)
{
    (void)ctx;
    (void)adu;
    (void)len;
    port.requests++;
    if (port.drop_every != 0u && port.requests % port.drop_every == 0u) {
        port.dropped++;
        return false;
    }
    return true;
}

static const ln_platform_t platform = {
    .ctx = NULL,
    .uart_write = p_uart_write,
    .millis = p_millis,
    .micros = p_micros,
    .set_level = p_set_level,
    .motor_command = p_motor_command,
    .motor_position = p_motor_position,
    .home_switch = p_home_switch,
    .eeprom_read = p_eeprom_read,
    .eeprom_write = p_eeprom_write,
    .accept_request = p_accept,
};

/* Edges of the moving/fading bits, timed in control ticks (virtual ms). */
static void observe(void)
{
    uint16_t st = ln_node_input(&port.node, LN_IR_STATUS);
    uint16_t rose = (uint16_t)(st & ~port.last_status);
    uint16_t fell = (uint16_t)(port.last_status & ~st);
    uint32_t now = port.node.ticks;
    if (rose & (1u << LN_STATUS_MOVING)) {
        port.move_start = now;
    }
    if (fell & (1u << LN_STATUS_MOVING)) {
        port.move_ticks = now - port.move_start;
    }
    if (rose & (1u << LN_STATUS_FADING)) {
        port.fade_start = now;
    }
    if (fell & (1u << LN_STATUS_FADING)) {
        port.fade_ticks = now - port.fade_start;
    }
    port.last_status = st;
}

static void start(void)
{
    port_options_t o;
    port_options(&o);
    clock_init();
    clock_last = clock_millis();
    pwm_init();
    stepper_init();
    for (uint8_t m = 0; m < STEPPER_MOTORS; m++) {
        stepper_set_stalled(m, (o.stalled >> m) & 1u);
    }
    nv_init(o.eeprom);
    port.drop_every = o.drop_every;
    (void)ln_node_init(&port.node, &platform, o.serial); /* every callback is set */
    if (o.unit > 0) {
        (void)ln_node_set_unit_id(&port.node, (uint8_t)o.unit);
    }
    if (o.baud > 0u) {
        (void)ln_node_set_baud(&port.node, o.baud);
    }
#ifdef LN_BOARD_QEMU
    /* The emulated line has no character timing: QEMU hands the firmware one
     * byte at a time when its I/O thread gets to it, and on a busy host gaps of
     * milliseconds of virtual time open inside a frame. Complete requests are
     * still delimited at once by the length rule; the silence that ends
     * anything else is widened from t3.5 to LN_QEMU_SILENCE_US. */
    port.node.rtu.t35_us = LN_QEMU_SILENCE_US;
#endif
    uint32_t t35 = port.node.rtu.t35_us;
    rs485_init(port.node.baud);
    rs485_set_silence(t35 * 3u / 7u, t35);
    console_init(115200u);
    iwdg_start();
}

int main(void);
int main(void)
{
    start();
    for (;;) {
        iwdg_refresh();
        /* Due ticks and silence-closed frames first; one tick per poll, so that the
         * moving/fading edges are timed to the tick. */
        uint32_t due = loop_time_due();
        do {
            loop_ms += due > 0u ? 1u : 0u;
            ln_node_poll(&port.node);
            observe();
        } while (due-- > 1u);
        uint8_t b;
        uint32_t t_us;
        while (rs485_take(&b, &t_us)) {
            ln_node_rx_at(&port.node, &b, 1u, t_us); /* each byte at its own time */
        }
        observe();
        char line[96];
        if (console_take(line, sizeof line)) {
            port_command(line);
        }
        uint32_t pm = irq_save(); /* sleep unless work arrived meanwhile */
        if (!rs485_rx_pending() && !console_pending()) {
            __asm__ volatile("wfi");
        }
        irq_restore(pm);
    }
}
