"""twin.setcache: tables kept per set, built once, and a build may itself use the cache."""

import threading

from twin.geometry import Mesh, box
from twin.setcache import for_set, forget


def _mesh() -> Mesh:
    return box((1.0, 1.0, 1.0))


def test_built_once_per_set_and_key():
    forget()
    mesh, calls = _mesh(), []
    for _ in range(3):
        assert for_set(mesh, ("a",), lambda: calls.append(1) or len(calls)) == 1
    assert for_set(mesh, ("b",), lambda: 7) == 7
    assert calls == [1]


def test_a_build_that_uses_the_cache_does_not_deadlock():
    """A build that asks for another table of the same set (a nested call) must finish."""
    forget()
    mesh, out = _mesh(), []

    def outer():
        return for_set(mesh, ("inner",), lambda: 2) + 1

    t = threading.Thread(target=lambda: out.append(for_set(mesh, ("outer",), outer)), daemon=True)
    t.start()
    t.join(5.0)
    assert out == [3], "a nested for_set call hung (the build ran under the cache's lock)"
