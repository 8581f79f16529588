/* Start-up options and the console commands (console.h). */
#include "console.h"
#include "port.h"
#include "rs485.h"
#include "pwm.h"
#include "semihost.h"
#include "stepper.h"

extern uint32_t _sstack[], _estack[]; /* stm32f405.ld */
#define STACK_PAINT 0xA5A5A5A5u

uint32_t port_stack_used(void)
{
    const uint32_t *p = _sstack;
    while (p < _estack && *p == STACK_PAINT) {
        p++;
    }
    return (uint32_t)((uintptr_t)_estack - (uintptr_t)p);
}

static bool streq(const char *a, const char *b)
{
    while (*a != '\0' && *a == *b) {
        a++, b++;
    }
    return *a == *b;
}

/* Next blank-separated word of *p, NUL-terminated in place; NULL at the end. */
static char *word(char **p)
{
    char *s = *p;
    while (*s == ' ' || *s == '\t') {
        s++;
    }
    if (*s == '\0') {
        *p = s;
        return NULL;
    }
    char *w = s;
    while (*s != '\0' && *s != ' ' && *s != '\t') {
        s++;
    }
    if (*s != '\0') {
        *s++ = '\0';
    }
    *p = s;
    return w;
}

#ifdef LN_BOARD_QEMU
/* Decimal (or 0x hex) number, at most max; false if not one. */
static bool number(const char *s, uint32_t max, uint32_t *out)
{
    uint32_t v = 0, base = 10;
    if (s == NULL || *s == '\0') {
        return false;
    }
    if (s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
        base = 16, s += 2;
    }
    for (; *s != '\0'; s++) {
        uint32_t d = (*s >= '0' && *s <= '9') ? (uint32_t)(*s - '0')
                     : (*s >= 'a' && *s <= 'f') ? (uint32_t)(*s - 'a' + 10)
                     : (*s >= 'A' && *s <= 'F') ? (uint32_t)(*s - 'A' + 10) : 99u;
        if (d >= base || v > (max - d) / base) {
            return false;
        }
        v = v * base + d;
    }
    *out = v;
    return true;
}

static int motor_index(const char *s)
{
    uint32_t n;
    for (int m = 0; s != NULL && m < LN_MOTOR_COUNT; m++) {
        if (streq(s, ln_motor_names[m])) {
            return m;
        }
    }
    return number(s, LN_MOTOR_COUNT - 1u, &n) ? (int)n : -1;
}

static char cmdline[256];

void port_options(port_options_t *o)
{
    *o = (port_options_t){.serial = 1u};
    if (sh_cmdline(cmdline, sizeof cmdline) != 0) {
        return;
    }
    char *p = cmdline;
    (void)word(&p); /* argv[0] */
    for (char *a = word(&p); a != NULL; a = word(&p)) {
        char *v = word(&p);
        uint32_t n = 0;
        if (streq(a, "--unit") && number(v, 247u, &n)) {
            o->unit = (int)n;
        } else if (streq(a, "--baud") && number(v, 4000000u, &n)) {
            o->baud = n;
        } else if (streq(a, "--serial") && number(v, 0xFFFFFFFFu, &n)) {
            o->serial = n;
        } else if (streq(a, "--drop-every") && number(v, 1000000u, &n)) {
            o->drop_every = n;
        } else if (streq(a, "--stall") && motor_index(v) >= 0) {
            o->stalled = (uint8_t)(o->stalled | (1u << motor_index(v)));
        } else if (streq(a, "--eeprom") && v != NULL) {
            o->eeprom = v;
        }
    }
}
#else
void port_options(port_options_t *o)
{
    /* The 96-bit unique device id (RM0090 39.1), folded to 32 bits. */
    const volatile uint32_t *uid = (const volatile uint32_t *)0x1FFF7A10u;
    *o = (port_options_t){.serial = uid[0] ^ uid[1] ^ uid[2]};
}
#endif

static void put_kv(const char *key, uint32_t v)
{
    console_puts(key);
    console_putu(v);
}

static void status_line(void)
{
    ln_node_t *n = &port.node;
    const volatile rs485_stats_t *rs = rs485_stats();
    put_kv("STATUS unit=", n->unit_id);
    put_kv(" level=", ln_node_input(n, LN_IR_LEVEL_OUT));
    put_kv(" duty=", pwm_get());
    console_puts(" pos=");
    for (uint8_t m = 0; m < LN_MOTOR_COUNT; m++) {
        console_puts(m == 0u ? "" : ",");
        console_puti(ln_reg_s16(ln_node_input(n, LN_IR_POS(m))));
    }
    console_puts(" status=");
    console_puthex(ln_node_input(n, LN_IR_STATUS), 4u);
    console_puts(" faults=");
    console_puthex(ln_node_input(n, LN_IR_FAULTS), 4u);
    put_kv(" commit=", ln_node_input(n, LN_IR_COMMIT_SEQ));
    put_kv(" requests=", port.requests);
    put_kv(" dropped=", port.dropped);
    put_kv(" replies=", rs->tx_frames);
    put_kv(" ticks=", n->ticks);
    put_kv(" move_ticks=", port.move_ticks);
    put_kv(" fade_ticks=", port.fade_ticks);
    put_kv(" stack_used=", port_stack_used());
    put_kv(" t15_gaps=", rs->t15_gaps);
    put_kv(" rx_bytes=", rs->rx_bytes);
    put_kv(" rx_dropped=", rs->rx_dropped);
    console_puts("\n");
}

static bool fault_command(const char *cmd, char *a, char *b)
{
#ifdef LN_BOARD_QEMU
    uint32_t n = 0;
    int m = motor_index(a);
    if (streq(cmd, "drop") && number(a, 1000000u, &n)) {
        port.drop_every = n;
        port.requests = 0u;
        put_kv("OK drop ", n);
    } else if (streq(cmd, "stall") && m >= 0) {
        stepper_set_stalled((uint8_t)m, true);
        console_puts("OK stall "), console_puts(ln_motor_names[m]);
    } else if (streq(cmd, "unstall") && (a == NULL || streq(a, "all"))) {
        for (uint8_t k = 0; k < LN_MOTOR_COUNT; k++) {
            stepper_set_stalled(k, false);
        }
        console_puts("OK unstall all");
    } else if (streq(cmd, "unstall") && m >= 0) {
        stepper_set_stalled((uint8_t)m, false);
        console_puts("OK unstall "), console_puts(ln_motor_names[m]);
    } else if (streq(cmd, "push") && m >= 0 && b != NULL) {
        bool neg = b[0] == '-';
        if (!number(b + (neg ? 1 : 0), 100000u, &n)) {
            return false;
        }
        stepper_push((uint8_t)m, neg ? -(int32_t)n : (int32_t)n);
        console_puts("OK push "), console_puts(ln_motor_names[m]), console_puts(" ");
        console_puts(b);
    } else {
        return false;
    }
    console_puts("\n");
    return true;
#else
    (void)cmd, (void)a, (void)b;
    return false;
#endif
}

void port_command(const char *line)
{
    static char buf[96];
    uint32_t i = 0;
    for (; line[i] != '\0' && i + 1u < sizeof buf; i++) {
        buf[i] = line[i]; /* word() splits in place; `line` is echoed on errors */
    }
    buf[i] = '\0';
    char *p = buf;
    char *cmd = word(&p);
    char *a = word(&p);
    char *b = word(&p);
    if (cmd == NULL) {
        console_puts("ERR empty command\n");
    } else if (streq(cmd, "status")) {
        status_line();
    } else if (streq(cmd, "help")) {
        console_puts("OK commands: drop N | stall MOTOR | unstall [MOTOR] | "
                     "push MOTOR STEPS | status\n");
    } else if (!fault_command(cmd, a, b)) {
        console_puts("ERR unknown command: "), console_puts(line), console_puts("\n");
    }
}
