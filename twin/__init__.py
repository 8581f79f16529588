"""twin: the physics of the lamp rig (Warn lamps in the Hearn & Baker model) and planning.

Pure data and pure functions; nothing here talks to devices or reads files.
"""
