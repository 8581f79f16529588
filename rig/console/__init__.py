"""The live console behind `rig serve`: a browser page that drives the rig and shows, at
every change, what the twin predicts at the targets (and what the sensors measure).

Layers, each a module: :mod:`rig.console.model` (the fader state in twin units, grand
master, blackout, park, and the one validation path of every change), :mod:`.buses` (one
worker per bus: at most one apply in flight, newest value wins, device polling),
:mod:`.twinview` (predictions, the preview and the false-colour map, coarse while
dragging), :mod:`.cues` (the cue file and fades), :mod:`.events` (the log),
:mod:`.service` (the console: everything above tied together, thread-safe),
:mod:`.app` (the HTTP/WebSocket API and the page, FastAPI). docs/console.md documents the
page, the cue file and the API.
"""
