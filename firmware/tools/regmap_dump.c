/* Prints the C register map as JSON in the shape of rig/registers.json, for
 * tools/check_regmap.py to compare. */
#include <stdio.h>

#include "lampnode/error.h"
#include "lampnode/regmap.h"

static void dump_regs(const char *key, const ln_reg_desc_t *regs, int n, int with_range)
{
    printf(" \"%s\": [\n", key);
    for (int i = 0; i < n; i++) {
        const ln_reg_desc_t *r = &regs[i];
        printf("  {\"name\": \"%s\", \"address\": %u, \"type\": \"%s\"", r->name,
               (unsigned)r->address, r->type == LN_S16 ? "s16" : "u16");
        if (with_range) {
            printf(", \"default\": %ld, \"min\": %ld, \"max\": %ld", (long)r->def, (long)r->min,
                   (long)r->max);
        }
        printf("}%s\n", i + 1 < n ? "," : "");
    }
    printf(" ],\n");
}

static void dump_bits(const char *key, const char *const *names, int n, int last)
{
    printf(" \"%s\": {", key);
    for (int i = 0; i < n; i++) {
        printf("\"%s\": %d%s", names[i], i, i + 1 < n ? ", " : "");
    }
    printf("}%s\n", last ? "" : ",");
}

int main(void)
{
    printf("{\n \"device\": \"lampnode\",\n \"regmap_version\": %u,\n \"device_id\": %u,\n",
           LN_REGMAP_VERSION, LN_DEVICE_ID);
    printf(" \"motors\": [");
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        printf("\"%s\"%s", ln_motor_names[m], m + 1 < LN_MOTOR_COUNT ? ", " : "");
    }
    printf("],\n");
    dump_regs("holding", ln_holding_regs, LN_HR_COUNT, 1);
    dump_regs("input", ln_input_regs, LN_IR_COUNT, 0);
    dump_bits("status_bits", ln_status_bit_names, 5, 0);
    dump_bits("fault_bits", ln_fault_bit_names, 7, 0);
    printf(" \"exceptions\": {\"illegal_function\": %d, \"illegal_address\": %d, "
           "\"illegal_value\": %d, \"device_failure\": %d, \"busy\": %d}\n",
           LN_ERR_ILLEGAL_FUNCTION, LN_ERR_ILLEGAL_ADDRESS, LN_ERR_ILLEGAL_VALUE,
           LN_ERR_DEVICE_FAILURE, LN_ERR_BUSY);
    printf("}\n");
    return 0;
}
