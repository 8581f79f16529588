"""The project's rooms have walls: no import cycle among twin's modules, no private name
imported across modules of rig/ and twin/, and nothing in twin/ imports rig/."""

from __future__ import annotations

import ast
import textwrap

from tests.structure.imports import ROOT, Module, cycles, graph, modules, private_uses


def test_twin_has_no_import_cycle():
    g = graph(modules("twin"))
    assert len(g) > 30 and sum(map(len, g.values())) > 50  # the walk found the imports
    assert cycles(g) == []


def test_no_private_name_crosses_a_module():
    known = modules("rig", "twin")
    found = [u for m in known.values() for u in private_uses(m, known)]
    assert found == []


def test_twin_does_not_import_rig():
    known = modules("rig", "twin")
    g = graph(known)
    assert [(m, d) for m, deps in g.items() if m.startswith("twin")
            for d in deps if d.split(".")[0] == "rig"] == []


def _fake(name: str, source: str, path: str = "x.py") -> Module:
    return Module(name, ROOT / path, ast.parse(textwrap.dedent(source)))


def test_the_walk_finds_a_cycle_through_any_import():
    """A lazy import inside a function and one under TYPE_CHECKING close a cycle too."""
    known = {
        "twin.a": _fake("twin.a", "from twin.b import f\n"),
        "twin.b": _fake("twin.b", "def f():\n    from twin.c import g\n"),
        "twin.c": _fake("twin.c", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                  "    from twin.a import h\n"),
        "twin.d": _fake("twin.d", "import twin.a\n"),
    }
    assert cycles(graph(known)) == [["twin.a", "twin.b", "twin.c"]]


def test_the_walk_finds_private_names():
    known = {
        "twin.a": _fake("twin.a", "_x = 1\n"),
        "twin.pkg": _fake("twin.pkg", "", "twin/pkg/__init__.py"),
        "twin.pkg.b": _fake("twin.pkg.b", "from twin.a import _x\nfrom twin.a import x as _y\n"),
        "twin.pkg.c": _fake("twin.pkg.c", "import twin.a\nfrom twin import a as m\n"
                                          "print(twin.a._x, m._x, m.__name__)\n"),
        "twin.pkg.d": _fake("twin.pkg.d", "from . import b\nb._z\nfrom .b import _w\n"),
    }
    found = [u for m in known.values() for u in private_uses(m, known)]
    assert found == ["twin.pkg.b:1: from twin.a import _x",
                     "twin.pkg.c:3: twin.a._x (module twin.a)",
                     "twin.pkg.c:3: m._x (module twin.a)",
                     "twin.pkg.d:3: from twin.pkg.b import _w",
                     "twin.pkg.d:2: b._z (module twin.pkg.b)"]
