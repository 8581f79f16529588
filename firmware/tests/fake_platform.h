/* A fake platform for tests and the fuzz target: simulated time, captured
 * UART output, ideal motors (they follow the command unless stalled), home
 * switches at raw position <= 0, and an EEPROM array that can fail. */
#ifndef LN_FAKE_PLATFORM_H
#define LN_FAKE_PLATFORM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lampnode/node.h"

#define FAKE_TX_MAX 4096u
#define FAKE_EEPROM_SIZE 64u

typedef struct fake_platform {
    ln_platform_t plat;
    uint32_t now_us;
    uint8_t tx[FAKE_TX_MAX];
    size_t tx_len;
    unsigned tx_frames;
    uint16_t duty;
    unsigned level_calls;
    int32_t raw_pos[LN_MOTOR_COUNT];
    bool stalled[LN_MOTOR_COUNT];
    int32_t max_step[LN_MOTOR_COUNT]; /* largest |step| commanded in one tick */
    uint8_t eeprom[FAKE_EEPROM_SIZE];
    bool eeprom_read_fails;
    bool eeprom_write_fails;
    unsigned drop_every;  /* drop every Nth accepted request; 0 = none */
    unsigned requests;
} fake_platform_t;

/* with_switches: provide home_switch (else positions are absolute). */
void fake_init(fake_platform_t *f, bool with_switches);

/* Advance simulated time by ms milliseconds, polling the node every 1 ms. */
void fake_run_ms(fake_platform_t *f, ln_node_t *node, uint32_t ms);

/* Send a request PDU to `unit` (CRC added), poll, and copy the reply ADU
 * (if any) into resp; returns the reply length (0 = silence). */
size_t fake_request(fake_platform_t *f, ln_node_t *node, uint8_t unit, const uint8_t *pdu,
                    size_t pdu_len, uint8_t *resp);

/* Build an ADU: unit + pdu + CRC into out; returns its length. */
size_t fake_adu(uint8_t unit, const uint8_t *pdu, size_t pdu_len, uint8_t *out);

/* Register helpers through Modbus (asserting a normal response). */
uint16_t fake_read_input(fake_platform_t *f, ln_node_t *node, uint16_t addr);
uint16_t fake_read_holding(fake_platform_t *f, ln_node_t *node, uint16_t addr);
/* Returns 0 on success or the exception code. */
int fake_write(fake_platform_t *f, ln_node_t *node, uint16_t addr, uint16_t value);

#endif
