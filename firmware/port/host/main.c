/* lampnode-sim: the lamp-node firmware on a pseudo-terminal.
 *
 *   lampnode-sim [--unit N]... [--baud B] [--eeprom FILE] [--serial N]
 *                [--drop-every N] [--stall MOTOR]... [--link PATH] [--verbose]
 *
 * --unit may be repeated: several nodes then share the one pty as they would
 * share one RS-485 line (each answers only its own unit id; node k gets
 * serial number N + k).
 *
 * Prints "PTY <slave path>" as its first stdout line, then runs the node in
 * real time (1 ms ticks from CLOCK_MONOTONIC) until SIGTERM, SIGINT or the
 * `quit` control command (EOF on stdin just ends the control channel). See
 * control.h for the stdin control protocol and ../../README.md for the rest. */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "control.h"
#include "host_platform.h"
#include "lampnode/node.h"

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

#define MAX_NODES 16

static void usage(FILE *to)
{
    fprintf(to, "usage: lampnode-sim [--unit N]... [--baud B] [--eeprom FILE] [--serial N]\n"
                "                    [--drop-every N] [--stall MOTOR]... [--link PATH]"
                " [--verbose]\n"
                "MOTOR is door_x_min, door_x_max, door_y_min, door_y_max, cone or 0..4.\n"
                "Repeat --unit to put several nodes on the one line.\n"
                "Prints 'PTY <path>' first; reads control commands on stdin (try 'help').\n");
}

static int parse_ulong(const char *s, unsigned long max, unsigned long *out)
{
    char *end = NULL;
    errno = 0;
    unsigned long v = strtoul(s, &end, 0);
    if (errno != 0 || end == s || *end != '\0' || v > max || s[0] == '-') {
        return -1;
    }
    *out = v;
    return 0;
}

typedef struct options {
    long units[MAX_NODES];
    int n_units;     /* 0: one node, unit id from EEPROM */
    long baud;       /* -1: from EEPROM */
    const char *eeprom;
    unsigned long serial;
    unsigned long drop_every;
    int stall[LN_MOTOR_COUNT];
    const char *link;
    int verbose;
} options_t;

static int add_unit(options_t *o, const char *v)
{
    unsigned long n = 0;
    if (parse_ulong(v, 247, &n) != 0 || n < 1) {
        fprintf(stderr, "lampnode-sim: --unit must be 1..247, not %s\n", v);
        return -1;
    }
    for (int k = 0; k < o->n_units; k++) {
        if (o->units[k] == (long)n) {
            fprintf(stderr, "lampnode-sim: unit %lu given twice\n", n);
            return -1;
        }
    }
    if (o->n_units == MAX_NODES) {
        fprintf(stderr, "lampnode-sim: at most %d units\n", MAX_NODES);
        return -1;
    }
    o->units[o->n_units++] = (long)n;
    return 0;
}

/* A number option: --NAME in min..max, else a one-line error. */
static int number_option(const char *name, const char *v, unsigned long min, unsigned long max,
                         unsigned long *out)
{
    if (parse_ulong(v, max, out) != 0 || *out < min) {
        fprintf(stderr, "lampnode-sim: --%s must be %lu..%lu, not %s\n", name, min, max, v);
        return -1;
    }
    return 0;
}

/* One option that takes a value. */
static int value_option(options_t *o, const char *a, const char *v)
{
    unsigned long n = 0;
    if (strcmp(a, "--unit") == 0) {
        return add_unit(o, v);
    }
    if (strcmp(a, "--baud") == 0) {
        int r = number_option("baud", v, 300, 4000000, &n);
        o->baud = (long)n;
        return r;
    }
    if (strcmp(a, "--serial") == 0) {
        return number_option("serial", v, 0, 0xFFFFFFFFul, &o->serial);
    }
    if (strcmp(a, "--drop-every") == 0) {
        return number_option("drop-every", v, 0, 1000000, &o->drop_every);
    }
    if (strcmp(a, "--stall") == 0) {
        int m = host_motor_index(v);
        if (m < 0) {
            fprintf(stderr, "lampnode-sim: unknown motor %s\n", v);
            return -1;
        }
        o->stall[m] = 1;
        return 0;
    }
    if (strcmp(a, "--eeprom") == 0) {
        o->eeprom = v;
        return 0;
    }
    if (strcmp(a, "--link") == 0) {
        o->link = v;
        return 0;
    }
    fprintf(stderr, "lampnode-sim: unknown option %s\n", a);
    usage(stderr);
    return -1;
}

static int parse_args(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof(*o));
    o->baud = -1;
    o->serial = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(0);
        } else if (strcmp(a, "--verbose") == 0) {
            o->verbose = 1;
        } else if (strcmp(a, "--pty") == 0) {
            continue; /* the only transport; accepted for symmetry */
        } else if (i + 1 == argc) {
            fprintf(stderr, "lampnode-sim: %s needs a value\n", a);
            return -1;
        } else if (value_option(o, a, argv[++i]) != 0) {
            return -1;
        }
    }
    if (o->eeprom != NULL && o->n_units > 1) {
        fprintf(stderr, "lampnode-sim: --eeprom needs a single --unit\n");
        return -1;
    }
    return 0;
}

static host_platform_t hosts[MAX_NODES];
static ln_node_t nodes[MAX_NODES];
static int n_nodes = 1;

/* One control line: "@UNIT command" for one node, else every node. */
static int run_control(const char *line, char *reply, size_t len)
{
    const char *cmd = line;
    int only = -1;
    if (line[0] == '@') {
        char *end = NULL;
        long unit = strtol(line + 1, &end, 10);
        for (int k = 0; k < n_nodes; k++) {
            if (nodes[k].unit_id == unit) {
                only = k;
            }
        }
        if (only < 0 || end == line + 1) {
            snprintf(reply, len, "ERR no node with unit %s", line + 1);
            return 0;
        }
        cmd = end;
    }
    int quit = 0;
    size_t used = 0;
    reply[0] = '\0';
    for (int k = 0; k < n_nodes; k++) {
        if (only >= 0 && k != only) {
            continue;
        }
        char one[512];
        quit |= control_line(&hosts[k], &nodes[k], cmd, one, sizeof one);
        if (used == 0u) {
            used = (size_t)snprintf(reply, len, "%s", one);
        } else if (strncmp(one, "STATUS", 6) == 0 && used < len) {
            used += (size_t)snprintf(reply + used, len - used, " | %s", one);
        }
        if (used >= len) {
            used = len - 1u;
        }
    }
    return quit;
}

/* Read stdin, run complete lines. Returns 1 to quit, -1 on EOF. */
static int service_stdin(char *acc, size_t *acc_len, size_t cap)
{
    char buf[256];
    ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
    if (n == 0) {
        return -1;
    }
    if (n < 0) {
        return (errno == EAGAIN || errno == EINTR) ? 0 : -1;
    }
    for (ssize_t i = 0; i < n; i++) {
        if (buf[i] == '\n') {
            acc[*acc_len] = '\0';
            char reply[4096];
            int quit = run_control(acc, reply, sizeof reply);
            *acc_len = 0;
            printf("%s\n", reply);
            fflush(stdout);
            if (quit) {
                return 1;
            }
        } else if (*acc_len + 1 < cap) {
            acc[(*acc_len)++] = buf[i];
        }
    }
    return 0;
}

/* If started with stdin/stdout/stderr closed, park /dev/null there, so the pty
 * cannot become fd 0 and be taken for the control channel. */
static void ensure_std_fds(void)
{
    for (int fd = 0; fd <= 2; fd++) {
        if (fcntl(fd, F_GETFD) == -1 && errno == EBADF) {
            int nfd = open("/dev/null", fd == 0 ? O_RDONLY : O_WRONLY);
            if (nfd >= 0 && nfd != fd) {
                dup2(nfd, fd);
                close(nfd);
            }
        }
    }
}

/* Stage 1: a platform and a node per unit. Returns 0 or the exit status. */
static int init_nodes(const options_t *o)
{
    n_nodes = o->n_units > 0 ? o->n_units : 1;
    for (int k = 0; k < n_nodes; k++) {
        host_platform_t *h = &hosts[k];
        char why[256];
        if (host_platform_init(h, o->eeprom, why, sizeof why) != 0) {
            fprintf(stderr, "lampnode-sim: --eeprom %s: %s\n", o->eeprom, why);
            return 2;
        }
        h->drop_every = (unsigned)o->drop_every;
        for (int m = 0; m < LN_MOTOR_COUNT; m++) {
            h->stalled[m] = o->stall[m] != 0;
        }
        ln_err_t err = ln_node_init(&nodes[k], &h->plat, (uint32_t)(o->serial + (unsigned)k));
        if (err != LN_OK) {
            fprintf(stderr, "lampnode-sim: node init failed: %s\n", ln_err_name(err));
            return 1;
        }
        if (o->n_units > 0) {
            ln_node_set_unit_id(&nodes[k], (uint8_t)o->units[k]);
        }
        if (o->baud > 0) {
            ln_node_set_baud(&nodes[k], (uint32_t)o->baud);
        }
    }
    return 0;
}

/* Stage 2: the line, one pty shared by every node, and the --link to it;
 * then "PTY <path>" on stdout. Returns 0 or the exit status. */
static int open_line(const options_t *o)
{
    char path[256];
    if (host_open_pty(&hosts[0], nodes[0].baud, path, sizeof path) != 0) {
        fprintf(stderr, "lampnode-sim: cannot open a pseudo-terminal: %s\n", strerror(errno));
        return 1;
    }
    for (int k = 1; k < n_nodes; k++) {
        hosts[k].master_fd = hosts[0].master_fd;
        hosts[k].slave_fd = hosts[0].slave_fd;
    }
    if (o->link != NULL) {
        unlink(o->link);
        if (symlink(path, o->link) != 0) {
            fprintf(stderr, "lampnode-sim: cannot link %s: %s\n", o->link, strerror(errno));
            host_close(&hosts[0]);
            return 1;
        }
    }
    printf("PTY %s\n", path);
    fflush(stdout);
    for (int k = 0; o->verbose && k < n_nodes; k++) {
        fprintf(stderr, "lampnode-sim: unit %u, %lu baud (t3.5 = %lu us), faults 0x%04x\n",
                (unsigned)nodes[k].unit_id, (unsigned long)nodes[k].baud,
                (unsigned long)nodes[k].rtu.t35_us, (unsigned)nodes[k].faults);
    }
    return 0;
}

/* Stage 3: SIGTERM/SIGINT end the run loop; a vanished client is no error. */
static void install_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
}

typedef struct control_channel {
    char line[512];
    size_t len;
    int open;
} control_channel_t;

/* Note the longest gap between loop passes (scheduling health, in `status`). */
static void note_loop_gap(uint32_t *last_pass)
{
    uint32_t now_pass = hosts[0].plat.micros(&hosts[0]);
    uint32_t gap = now_pass - *last_pass;
    *last_pass = now_pass;
    for (int k = 0; k < n_nodes; k++) {
        if (gap > hosts[k].loop_max_us) {
            hosts[k].loop_max_us = gap;
        }
    }
}

static void poll_nodes(void)
{
    for (int k = 0; k < n_nodes; k++) {
        ln_node_poll(&nodes[k]);
    }
}

/* One pass: wait up to 1 ms for line bytes or a control line, then run the
 * nodes. Returns 1 to stop. */
static int serve_pass(control_channel_t *cc)
{
    struct pollfd fds[2] = {
        {.fd = hosts[0].master_fd, .events = POLLIN, .revents = 0},
        {.fd = STDIN_FILENO, .events = POLLIN, .revents = 0},
    };
    int r = poll(fds, (nfds_t)(cc->open ? 2 : 1), 1);
    if (r < 0 && errno != EINTR) {
        fprintf(stderr, "lampnode-sim: poll: %s\n", strerror(errno));
        return 1;
    }
    /* Catch up on elapsed ticks before taking new bytes, so a request that waited
     * while we were not scheduled is not accounted as older than it is. */
    poll_nodes();
    if (r > 0 && (fds[0].revents & POLLIN)) {
        uint8_t buf[512];
        ssize_t n = read(hosts[0].master_fd, buf, sizeof buf);
        for (int k = 0; n > 0 && k < n_nodes; k++) {
            ln_node_rx(&nodes[k], buf, (size_t)n); /* every node hears the line */
        }
    }
    if (r > 0 && cc->open && (fds[1].revents & POLLNVAL)) {
        cc->open = 0;
    } else if (r > 0 && cc->open && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) {
        int s = service_stdin(cc->line, &cc->len, sizeof cc->line);
        if (s == 1) {
            return 1;
        }
        if (s < 0) {
            cc->open = 0; /* no controller: keep running */
        }
    }
    poll_nodes();
    return 0;
}

/* Stage 4: real time until a signal or `quit`. */
static void run(void)
{
    control_channel_t cc = {.len = 0, .open = 1};
    uint32_t last_pass = hosts[0].plat.micros(&hosts[0]);
    while (!stop_requested) {
        note_loop_gap(&last_pass);
        if (serve_pass(&cc)) {
            break;
        }
    }
}

/* Stage 5: remove the link, close the line. */
static void shut_down(const options_t *o)
{
    if (o->link != NULL) {
        unlink(o->link);
    }
    host_close(&hosts[0]);
    for (int k = 0; o->verbose && k < n_nodes; k++) {
        fprintf(stderr, "lampnode-sim: unit %u exiting (%lu requests, %lu dropped)\n",
                (unsigned)nodes[k].unit_id, hosts[k].requests, hosts[k].dropped);
    }
}

int main(int argc, char **argv)
{
    ensure_std_fds();
    options_t o;
    if (parse_args(argc, argv, &o) != 0) {
        return 2;
    }
    int rc = init_nodes(&o);
    if (rc == 0) {
        rc = open_line(&o);
    }
    if (rc != 0) {
        return rc;
    }
    install_signals();
    run();
    shut_down(&o);
    return 0;
}
