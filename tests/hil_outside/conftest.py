"""Outside-style hardware-in-the-loop tests: they are written as a user's suite would be.

Deliberately empty: the fixtures ``lamp_rig_sim`` and ``lampnode_firmware`` come from the
installed lamprig package's pytest plugin (its ``pytest11`` entry point), nothing here or in
the tests imports ``rig`` (tests/structure/test_hil_outside.py checks it).
"""
