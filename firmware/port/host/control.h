/* The simulator's run-time control protocol: one command per line on
 * stdin, one reply line on stdout (so a test harness can inject faults
 * while a Modbus client is talking to the node):
 *
 *   drop N            drop every Nth request addressed to us (0: none)
 *   stall MOTOR       MOTOR (name or 0..4) stops following its command
 *   unstall [MOTOR]   that motor (or all) follows again
 *   push MOTOR STEPS  displace a motor's plant by STEPS (an external knock)
 *   status            one line: unit, level, positions, status, faults, ...
 *   quit              exit cleanly (as on SIGTERM)
 *   help
 *
 * With several nodes on the line (--unit repeated) a command applies to all
 * of them, or to one when prefixed "@UNIT " (e.g. "@2 stall cone"); status
 * then joins one STATUS per node with " | ".
 *
 * Replies start with "OK", "STATUS" or "ERR". */
#ifndef LAMPNODE_HOST_CONTROL_H
#define LAMPNODE_HOST_CONTROL_H

#include <stddef.h>

#include "host_platform.h"

/* Handle one line (without the newline). Writes a reply into out. Returns 1
 * if the simulator should exit, else 0. */
int control_line(host_platform_t *h, ln_node_t *node, const char *line, char *out, size_t len);

#endif
