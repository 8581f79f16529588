/* The dimmer: a linear fade of the level over fade_ms, then an output curve.
 *
 * Units: level 0..65535 (1/65535 of full output), time in 1 ms ticks.
 * During a fade started at level L0 towards L1 over T ms, after t ticks the
 * level is L0 + (L1 - L0) * t / T (integer division, truncated towards L0),
 * and exactly L1 from tick T on. T = 0 jumps at once.
 *
 * Output curve: the platform gets duty = round(level^2 / 65535) (square
 * law, so equal level steps look roughly equally bright); the input
 * register level_out reports the level before the curve.
 */
#ifndef LAMPNODE_DIMMER_H
#define LAMPNODE_DIMMER_H

#include <stdbool.h>
#include <stdint.h>

typedef struct ln_dimmer {
    uint16_t level;   /* now */
    uint16_t start;   /* at the start of the fade */
    uint16_t target;
    uint16_t fade_ms;
    uint16_t elapsed; /* ticks since the start of the fade */
} ln_dimmer_t;

void ln_dimmer_init(ln_dimmer_t *d, uint16_t level);

/* Start a fade from the present level to target over fade_ms. */
void ln_dimmer_fade_to(ln_dimmer_t *d, uint16_t target, uint16_t fade_ms);

/* One 1 ms tick. */
void ln_dimmer_tick(ln_dimmer_t *d);

bool ln_dimmer_fading(const ln_dimmer_t *d);

/* The output curve: level -> PWM duty. */
uint16_t ln_dimmer_curve(uint16_t level);

#endif
