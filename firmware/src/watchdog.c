#include "lampnode/watchdog.h"

void ln_watchdog_init(ln_watchdog_t *w)
{
    w->idle_ms = 0;
    w->tripped = false;
}

void ln_watchdog_feed(ln_watchdog_t *w)
{
    w->idle_ms = 0;
}

void ln_watchdog_reset(ln_watchdog_t *w)
{
    w->idle_ms = 0;
    w->tripped = false;
}

bool ln_watchdog_tick(ln_watchdog_t *w, uint16_t timeout_ms)
{
    if (w->idle_ms < UINT32_MAX) {
        w->idle_ms++;
    }
    if (timeout_ms == 0u || w->tripped) {
        return false;
    }
    if (w->idle_ms >= timeout_ms) {
        w->tripped = true;
        return true;
    }
    return false;
}
