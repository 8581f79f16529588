#include "control.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int word(const char **p, char *w, size_t len)
{
    while (**p == ' ' || **p == '\t') {
        (*p)++;
    }
    size_t n = 0;
    while (**p != '\0' && **p != ' ' && **p != '\t' && **p != '\r') {
        if (n + 1 < len) {
            w[n++] = **p;
        }
        (*p)++;
    }
    w[n] = '\0';
    return n > 0;
}

static void status_line(host_platform_t *h, ln_node_t *node, char *out, size_t len)
{
    int32_t pos[LN_MOTOR_COUNT];
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        pos[m] = ln_reg_s16(ln_node_input(node, LN_IR_POS(m)));
    }
    snprintf(out, len,
             "STATUS unit=%u level=%u duty=%u pos=%ld,%ld,%ld,%ld,%ld status=0x%04x "
             "faults=0x%04x commit=%u requests=%lu dropped=%lu replies=%lu loop_max_us=%lu",
             (unsigned)node->unit_id, (unsigned)ln_node_input(node, LN_IR_LEVEL_OUT),
             (unsigned)h->duty, (long)pos[0], (long)pos[1], (long)pos[2], (long)pos[3],
             (long)pos[4], (unsigned)ln_node_input(node, LN_IR_STATUS),
             (unsigned)ln_node_input(node, LN_IR_FAULTS),
             (unsigned)ln_node_input(node, LN_IR_COMMIT_SEQ), h->requests, h->dropped,
             h->tx_frames, (unsigned long)h->loop_max_us);
}

int control_line(host_platform_t *h, ln_node_t *node, const char *line, char *out, size_t len)
{
    char cmd[32], a[32], b[32];
    const char *p = line;
    if (!word(&p, cmd, sizeof cmd)) {
        snprintf(out, len, "ERR empty command");
        return 0;
    }
    int has_a = word(&p, a, sizeof a);
    int has_b = word(&p, b, sizeof b);
    char *end = NULL;

    if (strcmp(cmd, "drop") == 0 && has_a) {
        long n = strtol(a, &end, 10);
        if (*end != '\0' || n < 0) {
            snprintf(out, len, "ERR drop wants N >= 0");
            return 0;
        }
        h->drop_every = (unsigned)n;
        h->requests = 0;
        snprintf(out, len, "OK drop %ld", n);
    } else if (strcmp(cmd, "stall") == 0 && has_a) {
        int m = host_motor_index(a);
        if (m < 0) {
            snprintf(out, len, "ERR unknown motor %s", a);
            return 0;
        }
        h->stalled[m] = true;
        snprintf(out, len, "OK stall %s", ln_motor_names[m]);
    } else if (strcmp(cmd, "unstall") == 0) {
        if (has_a && strcmp(a, "all") != 0) {
            int m = host_motor_index(a);
            if (m < 0) {
                snprintf(out, len, "ERR unknown motor %s", a);
                return 0;
            }
            h->stalled[m] = false;
            snprintf(out, len, "OK unstall %s", ln_motor_names[m]);
        } else {
            for (int m = 0; m < LN_MOTOR_COUNT; m++) {
                h->stalled[m] = false;
            }
            snprintf(out, len, "OK unstall all");
        }
    } else if (strcmp(cmd, "push") == 0 && has_a && has_b) {
        int m = host_motor_index(a);
        long d = strtol(b, &end, 10);
        if (m < 0 || *end != '\0' || d < -100000 || d > 100000) {
            snprintf(out, len, "ERR push wants MOTOR STEPS");
            return 0;
        }
        h->raw_pos[m] += (int32_t)d;
        snprintf(out, len, "OK push %s %ld", ln_motor_names[m], d);
    } else if (strcmp(cmd, "status") == 0) {
        status_line(h, node, out, len);
    } else if (strcmp(cmd, "quit") == 0 || strcmp(cmd, "exit") == 0) {
        snprintf(out, len, "OK quit");
        return 1;
    } else if (strcmp(cmd, "help") == 0) {
        snprintf(out, len,
                 "OK commands: drop N | stall MOTOR | unstall [MOTOR] | push MOTOR STEPS | "
                 "status | quit");
    } else {
        snprintf(out, len, "ERR unknown command: %s", line);
    }
    return 0;
}
