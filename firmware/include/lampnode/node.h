/* The lamp node: register map + Modbus slave + motion + dimmer + watchdog +
 * persistent settings, on top of the platform contract (platform.h).
 *
 * Life cycle:
 *   ln_node_init(&node, &platform, serial);   loads EEPROM, starts homing
 *   ln_node_set_unit_id() / ln_node_set_baud() optional overrides (jumpers)
 *   loop: ln_node_rx(&node, bytes, n) for received bytes,
 *         ln_node_poll(&node) often (at least every millisecond or two).
 * ln_node_poll() runs one control tick (ln_node_tick) per elapsed
 * millisecond of platform.millis() (at most LN_NODE_MAX_CATCHUP_MS per call,
 * later ones are dropped) and closes RTU frames after silence.
 *
 * Commit semantics (rig/registers.json): setpoint registers are staged;
 * writing N (1..65535) to `commit` copies level_sp and the five *_sp to the
 * active targets at once (motor targets clamped to their _lo and _hi limits,
 * fault setpoint_clamped latched if any was clamped; the level fades over
 * fade_ms from where it is), sets commit_seq = N and re-arms a tripped
 * watchdog. Limits, speed and acceleration act immediately; a limit change
 * does not move a motor until the next commit.
 */
#ifndef LAMPNODE_NODE_H
#define LAMPNODE_NODE_H

#include <stddef.h>
#include <stdint.h>

#include "lampnode/dimmer.h"
#include "lampnode/eeprom.h"
#include "lampnode/error.h"
#include "lampnode/modbus_pdu.h"
#include "lampnode/modbus_rtu.h"
#include "lampnode/motion.h"
#include "lampnode/platform.h"
#include "lampnode/regmap.h"
#include "lampnode/watchdog.h"

#define LN_NODE_MAX_CATCHUP_MS 1000u

typedef struct ln_node {
    const ln_platform_t *plat;
    ln_rtu_t rtu;
    ln_mb_registers_t regs;
    uint16_t hr[LN_HR_COUNT];      /* holding registers as read back */
    ln_motor_t motors[LN_MOTOR_COUNT];
    ln_dimmer_t dimmer;
    ln_watchdog_t watchdog;
    uint32_t serial;
    uint32_t baud;                 /* in effect (for t3.5) */
    uint32_t last_ms;              /* platform millis() of the last tick */
    uint32_t ticks;                /* control ticks run since init */
    uint32_t tx_errors;
    uint16_t commit_seq;
    uint16_t faults;
    uint16_t duty;                 /* last value given to set_level */
    uint8_t unit_id;               /* in effect */
} ln_node_t;

/* Initialise: EEPROM settings (defaults if blank; defaults and fault
 * eeprom_corrupt if corrupt or unreadable), registers, output off, homing
 * started. Returns LN_ERR_INVALID_ARG if a required callback is missing. */
ln_err_t ln_node_init(ln_node_t *node, const ln_platform_t *plat, uint32_t serial);

/* Overrides of the persisted unit id (1..247) and baud rate (bit/s). */
ln_err_t ln_node_set_unit_id(ln_node_t *node, uint8_t unit_id);
ln_err_t ln_node_set_baud(ln_node_t *node, uint32_t baud);

/* Bytes received now (timestamp from micros(), or millis()*1000). */
void ln_node_rx(ln_node_t *node, const uint8_t *data, size_t n);
/* Bytes received at an explicit microsecond timestamp (UART ISR capture). */
void ln_node_rx_at(ln_node_t *node, const uint8_t *data, size_t n, uint32_t t_us);

void ln_node_poll(ln_node_t *node);

/* Exactly one 1 ms control step (ln_node_poll calls it; tests may too). */
void ln_node_tick(ln_node_t *node);

/* Register access as the Modbus layer does it (also for tests and ports). */
ln_err_t ln_node_read_holding(ln_node_t *node, uint16_t addr, uint16_t count, uint16_t *out);
ln_err_t ln_node_read_input(ln_node_t *node, uint16_t addr, uint16_t count, uint16_t *out);
ln_err_t ln_node_write_holding(ln_node_t *node, uint16_t addr, uint16_t count,
                               const uint16_t *values);

/* One input register (0 for an address past the end). */
uint16_t ln_node_input(ln_node_t *node, uint16_t addr);

#endif
