"""Hardware-in-the-loop kit: a simulated lamp rig for testing your own controller.

The pytest fixtures ``lamp_rig_sim`` and ``lampnode_firmware`` (rig/hil/plugin.py, loaded
through the ``pytest11`` entry point) return a :class:`SimRig`; :func:`start_rig` starts one
outside pytest. See docs/hil.md.
"""

from rig.hil.handle import SimError, SimRig, TrafficLog, start_rig

__all__ = ["SimError", "SimRig", "TrafficLog", "start_rig"]
