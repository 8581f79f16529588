#include "lampnode/error.h"

const char *ln_err_name(ln_err_t err)
{
    switch (err) {
    case LN_OK: return "LN_OK";
    case LN_ERR_ILLEGAL_FUNCTION: return "LN_ERR_ILLEGAL_FUNCTION";
    case LN_ERR_ILLEGAL_ADDRESS: return "LN_ERR_ILLEGAL_ADDRESS";
    case LN_ERR_ILLEGAL_VALUE: return "LN_ERR_ILLEGAL_VALUE";
    case LN_ERR_DEVICE_FAILURE: return "LN_ERR_DEVICE_FAILURE";
    case LN_ERR_BUSY: return "LN_ERR_BUSY";
    case LN_ERR_INVALID_ARG: return "LN_ERR_INVALID_ARG";
    case LN_ERR_IO: return "LN_ERR_IO";
    case LN_ERR_CRC: return "LN_ERR_CRC";
    case LN_ERR_EEPROM_BLANK: return "LN_ERR_EEPROM_BLANK";
    case LN_ERR_EEPROM_CORRUPT: return "LN_ERR_EEPROM_CORRUPT";
    }
    return "LN_ERR_UNKNOWN";
}
