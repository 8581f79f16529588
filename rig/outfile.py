"""Which format a file named on the command line is written in, checked before any work.

A picture option (`rig render --out`, `rig map --out`, `rig fixture --plot`) writes the
format its extension names, among those matplotlib writes here (Pillow for the raster
ones): :data:`RASTER` for a preview (pixels), :data:`FIGURES` for a figure (also vector:
PDF, SVG, EPS). Any other extension, or none, is refused in one line naming the option and
the extension, before anything is computed or written (a `.txt` or extensionless name used
to get PNG bytes).

A data option (JSON, CSV, HTML, JSON Lines) is text: a name with no extension, `.txt`, or a
device such as `/dev/stdout` is fine, but an extension that names another format (`--out
plan.png` for settings JSON, `--csv floor.json`) is refused the same way: a reader that goes
by the extension would misread the file.
"""

from __future__ import annotations

from pathlib import Path

from rig.errors import ConfigError

#: preview images (pixels): extension → the format written
RASTER: dict[str, str] = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".tif": "tiff",
                          ".tiff": "tiff", ".webp": "webp"}
#: figures (maps, plots): the raster formats and vector ones
FIGURES: dict[str, str] = {**RASTER, ".pdf": "pdf", ".svg": "svg", ".eps": "eps"}
#: text formats the commands write: format → its extensions
DATA: dict[str, tuple[str, ...]] = {"JSON": (".json",), "CSV": (".csv",),
                                    "HTML": (".html", ".htm"),
                                    "JSON Lines": (".jsonl", ".ndjson")}
#: extensions that name some other format: refused for a data option that is not theirs
_OTHERS = {**{e: e[1:].upper() for e in FIGURES}, ".gif": "GIF", ".toml": "TOML",
           ".ies": "IES", ".ldt": "EULUMDAT", ".xml": "XML", ".yaml": "YAML", ".yml": "YAML",
           **{e: name for name, exts in DATA.items() for e in exts}}


def _ext(path: str | Path) -> str:
    return Path(str(path)).suffix.lower()


def picture_format(path: str | Path, option: str, formats: dict[str, str] = FIGURES) -> str:
    """The format (matplotlib's name: "png", "jpeg", "pdf", ...) that ``path``'s extension
    names among ``formats``; a :class:`ConfigError` naming ``option`` and the extension
    else."""
    ext = _ext(path)
    if ext in formats:
        return formats[ext]
    named = f"{ext} is not a picture format" if ext else "no extension to say the format"
    raise ConfigError(f"'{path}': {named}; the extension picks one of {', '.join(formats)}",
                      key=option)


def check_data_name(path: str | Path | None, option: str, kind: str) -> None:
    """Refuse a ``kind`` (a :data:`DATA` key) file whose extension names another format;
    no extension, `.txt` and unknown ones are accepted (text is text)."""
    if path is None:
        return
    ext = _ext(path)
    if ext in DATA[kind] or ext not in _OTHERS:
        return
    raise ConfigError(f"'{path}' names a {_OTHERS[ext]} file, but this writes {kind}; "
                      f"name it {' or '.join('*' + e for e in DATA[kind])}", key=option)


__all__ = ["DATA", "FIGURES", "RASTER", "check_data_name", "picture_format"]
