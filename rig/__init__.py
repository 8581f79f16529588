"""rig: the lamp-rig controller, its configuration and its command line."""
