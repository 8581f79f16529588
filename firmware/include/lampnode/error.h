/* The one error enum of the lamp-node firmware.
 *
 * Positive values are exactly the Modbus exception codes, so a register
 * handler can return one and the protocol layer sends it as the exception
 * without a translation table. Negative values are internal conditions
 * that never appear on the wire as such. LN_OK is 0.
 */
#ifndef LAMPNODE_ERROR_H
#define LAMPNODE_ERROR_H

typedef enum ln_err {
    LN_OK = 0,

    /* Modbus exception codes (values as on the wire). */
    LN_ERR_ILLEGAL_FUNCTION = 1,
    LN_ERR_ILLEGAL_ADDRESS = 2,
    LN_ERR_ILLEGAL_VALUE = 3,
    LN_ERR_DEVICE_FAILURE = 4,
    LN_ERR_BUSY = 6,

    /* Internal conditions. */
    LN_ERR_INVALID_ARG = -1,   /* a NULL pointer or out-of-range argument */
    LN_ERR_IO = -2,            /* a platform callback reported failure   */
    LN_ERR_CRC = -3,           /* CRC mismatch (frame or EEPROM image)   */
    LN_ERR_EEPROM_BLANK = -4,  /* EEPROM image never written (all 0xFF)  */
    LN_ERR_EEPROM_CORRUPT = -5 /* bad magic, length, CRC or field range  */
} ln_err_t;

/* A short constant name for logs, e.g. "LN_ERR_CRC". Never NULL. */
const char *ln_err_name(ln_err_t err);

#endif
