"""The outside-style HIL tests are written as a user's suite: nothing in tests/hil_outside or
examples/hil imports the project (rig, twin, tests), their conftest defines no fixture or
plugin, and the fixtures they use come from the pytest11 entry point of pyproject.toml."""

from __future__ import annotations

import ast
import importlib.metadata
import json
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUTSIDE = [ROOT / "tests" / "hil_outside", ROOT / "examples" / "hil"]
PROJECT = {"rig", "twin", "tests", "benchmarks"}


def imported(tree: ast.AST) -> list[str]:
    """Every module an import statement names, anywhere in the tree (lazy ones too)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            out.append("." * node.level + (node.module or ""))
    return out


def project_imports(path: Path) -> list[str]:
    names = imported(ast.parse(path.read_text(), str(path)))
    return [n for n in names if n.startswith(".") or n.split(".")[0] in PROJECT]


def test_outside_tests_import_nothing_of_the_project():
    files = [f for d in OUTSIDE for f in sorted(d.rglob("*.py"))]
    assert len(files) >= 3 and any(f.name == "test_third_party_client.py" for f in files)
    assert {f: project_imports(f) for f in files} == {f: [] for f in files}
    assert not (ROOT / "tests" / "hil_outside" / "__init__.py").exists()  # not our package


def test_the_check_catches_a_project_import(tmp_path):
    bad = tmp_path / "t.py"
    bad.write_text("import json\ndef f():\n    from rig.hil import SimRig\nfrom . import x\n")
    assert sorted(project_imports(bad)) == [".", "rig.hil"]


def test_the_outside_conftest_defines_nothing():
    tree = ast.parse((ROOT / "tests" / "hil_outside" / "conftest.py").read_text())
    body = [n for n in tree.body if not (isinstance(n, ast.Expr) and
                                         isinstance(n.value, ast.Constant))]
    assert body == []  # a docstring only: the fixtures are the installed plugin's


def test_the_fixtures_come_from_the_pytest11_entry_point():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["entry-points"]["pytest11"] == {"lamprig": "rig.hil.plugin"}
    plugin = ast.parse((ROOT / "rig" / "hil" / "plugin.py").read_text())
    fixtures = {f.name for f in plugin.body if isinstance(f, ast.FunctionDef)
                and any("fixture" in ast.unparse(d) for d in f.decorator_list)}
    assert fixtures == {"lamp_rig_sim", "lampnode_firmware"}


def test_an_install_of_this_tree_registers_the_plugin():
    """Where lamprig is installed from this very tree (CI), its entry point is there."""
    dist = importlib.metadata.distribution("lamprig")
    url = json.loads(dist.read_text("direct_url.json") or "{}").get("url", "")
    if url.removeprefix("file://").rstrip("/") != str(ROOT):
        return  # installed from another checkout (a worktree's shared install)
    eps = dist.entry_points.select(group="pytest11")
    assert [(e.name, e.value) for e in eps] == [("lamprig", "rig.hil.plugin")]
