#!/usr/bin/env python3
"""Check the C register map against rig/registers.json (the single source of truth).

Usage: check_regmap.py REGISTERS_JSON REGMAP_DUMP_BINARY
       check_regmap.py --self-test REGISTERS_JSON REGMAP_DUMP_BINARY

The dump binary prints the C tables (src/regmap.c, the bit enums in
include/lampnode/regmap.h, the error enum) as JSON. Every register's name,
address, type, default, min and max, the motor list, the status and fault bit
numbers, the exception codes, device_id and regmap_version must agree; any
difference is listed and the exit status is 1. The C code also depends on
the addresses through the enums in regmap.h, which the dump is built from.

--self-test perturbs a copy of the JSON in several ways and checks that each
perturbation is reported, so a comparison that silently passes is caught.
"""

import copy
import json
import subprocess
import sys

HOLDING_FIELDS = ("name", "address", "type", "default", "min", "max")
INPUT_FIELDS = ("name", "address", "type")


def compare(spec: dict, c: dict) -> list[str]:
    errors = []
    for key in ("device", "regmap_version", "device_id", "motors"):
        if spec.get(key) != c.get(key):
            errors.append(f"{key}: json {spec.get(key)!r} != C {c.get(key)!r}")
    for table, fields in (("holding", HOLDING_FIELDS), ("input", INPUT_FIELDS)):
        js, cs = spec.get(table, []), c.get(table, [])
        if len(js) != len(cs):
            errors.append(f"{table}: json has {len(js)} registers, C has {len(cs)}")
        for i, (j, k) in enumerate(zip(js, cs, strict=False)):
            for f in fields:
                if j.get(f) != k.get(f):
                    errors.append(f"{table}[{i}].{f}: json {j.get(f)!r} != C {k.get(f)!r}")
        addrs = [r.get("address") for r in js]
        if addrs != list(range(len(js))):
            errors.append(f"{table}: json addresses are not 0..{len(js) - 1} in order")
    for key in ("status_bits", "fault_bits", "exceptions"):
        if spec.get(key) != c.get(key):
            errors.append(f"{key}: json {spec.get(key)!r} != C {c.get(key)!r}")
    return errors


def self_test(spec: dict, c: dict) -> int:
    def perturbations():
        for table in ("holding", "input"):
            for f in ("name", "address", "type"):
                s = copy.deepcopy(spec)
                r = s[table][3]
                r[f] = r[f] + 1 if isinstance(r[f], int) else r[f] + "_x"
                yield f"{table}[3].{f}", s
        for f in ("default", "min", "max"):
            s = copy.deepcopy(spec)
            s["holding"][9][f] += 1
            yield f"holding[9].{f}", s
        s = copy.deepcopy(spec)
        s["holding"].append({"name": "extra", "address": len(s["holding"]), "type": "u16",
                             "default": 0, "min": 0, "max": 1})
        yield "extra holding register", s
        s = copy.deepcopy(spec)
        s["fault_bits"]["stall_cone"] = 9
        yield "fault bit", s
        s = copy.deepcopy(spec)
        s["exceptions"]["busy"] = 5
        yield "exception code", s
        s = copy.deepcopy(spec)
        s["motors"].reverse()
        yield "motor order", s

    bad = 0
    for what, s in perturbations():
        if not compare(s, c):
            print(f"self-test: perturbing {what} was NOT detected")
            bad += 1
    if compare(spec, c):
        print("self-test: the unperturbed map does not match")
        bad += 1
    print("self-test", "failed" if bad else "passed")
    return 1 if bad else 0


def main(argv: list[str]) -> int:
    selftest = "--self-test" in argv
    args = [a for a in argv if a != "--self-test"]
    if len(args) != 2:
        print(__doc__)
        return 2
    with open(args[0], encoding="utf-8") as fh:
        spec = json.load(fh)
    out = subprocess.run([args[1]], check=True, capture_output=True, text=True).stdout
    c = json.loads(out)
    if selftest:
        return self_test(spec, c)
    errors = compare(spec, c)
    for e in errors:
        print("MISMATCH", e)
    if errors:
        print(f"{len(errors)} difference(s) between {args[0]} and the C register map")
        return 1
    print("C register map matches", args[0])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
