/* Host port: the platform callbacks on a POSIX machine.
 *
 * UART   the master side of a pseudo-terminal (non-blocking); the slave side
 *        is kept open by us so the master never sees EIO/HUP when clients
 *        come and go, and stale unread output is flushed before each reply.
 * time   CLOCK_MONOTONIC.
 * level  remembered (printed by the `status` control command).
 * motors an ideal plant: the measured position follows the command at once
 *        unless the motor is stalled; home switch closed at raw position
 *        <= 0; motors power up parked on their switches (raw 0).
 * EEPROM an in-memory image, optionally backed by a file (eeprom_file.h:
 *        a regular file only, written through on every save, atomically).
 */
#ifndef LAMPNODE_HOST_PLATFORM_H
#define LAMPNODE_HOST_PLATFORM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lampnode/node.h"

#define HOST_EEPROM_SIZE 256u

typedef struct host_platform {
    ln_platform_t plat;
    int master_fd;
    int slave_fd;
    int32_t raw_pos[LN_MOTOR_COUNT];
    bool stalled[LN_MOTOR_COUNT];
    uint16_t duty;
    uint8_t eeprom[HOST_EEPROM_SIZE];
    const char *eeprom_path; /* NULL: not persisted */
    unsigned drop_every;     /* drop every Nth request addressed to us; 0 = none */
    unsigned long requests;  /* requests addressed to us (incl. dropped) */
    unsigned long dropped;
    unsigned long tx_frames;
    uint32_t loop_max_us; /* longest gap between main-loop passes (scheduling health) */
} host_platform_t;

/* Fill the callbacks; load the EEPROM file if given (see eeprom_file.h: a
 * missing file is a blank EEPROM). Returns 0, or -1 with a one-line reason in
 * why if the path is refused or unreadable. */
int host_platform_init(host_platform_t *h, const char *eeprom_path, char *why, size_t why_len);

/* Open the pseudo-terminal (raw, no echo, at `baud` nominally). Writes the
 * slave path into path (size len). Returns 0 or -1 with errno set. */
int host_open_pty(host_platform_t *h, uint32_t baud, char *path, unsigned len);

void host_close(host_platform_t *h);

/* Index of a motor named or numbered by s, or -1. */
int host_motor_index(const char *s);

#endif
