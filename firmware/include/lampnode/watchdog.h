/* Communication watchdog: trips when no valid frame addressed to this unit
 * (or broadcast) has arrived for timeout_ms ticks. timeout 0 disables it.
 * Once tripped it stays tripped until ln_watchdog_reset() (the node does
 * that on the next commit); feeding only restarts the timer. */
#ifndef LAMPNODE_WATCHDOG_H
#define LAMPNODE_WATCHDOG_H

#include <stdbool.h>
#include <stdint.h>

typedef struct ln_watchdog {
    uint32_t idle_ms; /* ticks since the last feed (saturates) */
    bool tripped;
} ln_watchdog_t;

void ln_watchdog_init(ln_watchdog_t *w);
void ln_watchdog_feed(ln_watchdog_t *w);
void ln_watchdog_reset(ln_watchdog_t *w);

/* One 1 ms tick; returns true only on the tick it trips. */
bool ln_watchdog_tick(ln_watchdog_t *w, uint16_t timeout_ms);

#endif
