/* What the port's modules share: the node, its start-up options, and what the
 * main loop observes (for the console's status line). */
#ifndef LN_STM32F4_PORT_H
#define LN_STM32F4_PORT_H

#include <stdbool.h>
#include <stdint.h>

#include "lampnode/node.h"

typedef struct port_options {
    int unit;          /* 0: from EEPROM */
    uint32_t baud;     /* 0: from EEPROM */
    uint32_t serial;
    const char *eeprom; /* emulated board: host file, NULL = RAM only */
    uint32_t drop_every;
    uint8_t stalled;   /* bit m: motor m stalled from the start */
} port_options_t;

typedef struct port_state {
    ln_node_t node;
    uint32_t requests; /* addressed to us (or broadcast), dropped included */
    uint32_t dropped;
    uint32_t drop_every;
    uint32_t move_start, move_ticks; /* duration of the last completed move, in ticks */
    uint32_t fade_start, fade_ticks; /* and of the last fade */
    uint16_t last_status;
} port_state_t;

extern port_state_t port;

/* Emulated board: parse QEMU's semihosting command line (lampnode-sim's
 * options); real board: the defaults and the chip's unique id as serial. */
void port_options(port_options_t *o);
/* Run one console line, write its one reply line. */
void port_command(const char *line);
/* Bytes of stack ever used (painted at reset, scanned now). */
uint32_t port_stack_used(void);

#endif
