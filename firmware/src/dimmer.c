#include "lampnode/dimmer.h"

void ln_dimmer_init(ln_dimmer_t *d, uint16_t level)
{
    d->level = level;
    d->start = level;
    d->target = level;
    d->fade_ms = 0;
    d->elapsed = 0;
}

void ln_dimmer_fade_to(ln_dimmer_t *d, uint16_t target, uint16_t fade_ms)
{
    d->start = d->level;
    d->target = target;
    d->fade_ms = fade_ms;
    d->elapsed = 0;
    if (fade_ms == 0u) {
        d->level = target;
    }
}

void ln_dimmer_tick(ln_dimmer_t *d)
{
    if (d->level == d->target) {
        return;
    }
    if (d->elapsed < d->fade_ms) {
        d->elapsed++;
    }
    if (d->elapsed >= d->fade_ms) {
        d->level = d->target;
        return;
    }
    int32_t diff = (int32_t)d->target - (int32_t)d->start;
    int64_t step = ((int64_t)diff * d->elapsed) / d->fade_ms;
    d->level = (uint16_t)((int32_t)d->start + (int32_t)step);
}

bool ln_dimmer_fading(const ln_dimmer_t *d)
{
    return d->level != d->target;
}

uint16_t ln_dimmer_curve(uint16_t level)
{
    uint32_t sq = (uint32_t)level * (uint32_t)level;
    return (uint16_t)((sq + 32767u) / 65535u);
}
