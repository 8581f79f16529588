"""One controller per bus: a host lock per bus, held for a whole `rig apply` (or a whole
session of applies and sensor reads: a calibration's measurement, a closed loop).

Two applies on one rig would interleave: one run's commit activates the setpoints the other
staged, and each then reports a cue it did not set. So an apply takes, before its first
request, an exclusive lock on every bus it will use — in one fixed order, without waiting —
and a second controller is refused, with nothing sent, by a one-line error that names the
bus and the holder (pid, host, what it runs, since when). A controller that works the rig in
turns — apply, read the light sensors on the same lines, apply again — holds the locks for
its whole session (:func:`session_locks`), so no other controller's apply or sensor read
can come between its own.

The locks are ``flock`` locks on files in ``$LAMPRIG_LOCK_DIR`` (default
``<tmp>/lamprig-locks``): the kernel drops a lock when its holder exits, however it exits
(``kill -9`` too), so a crash leaves no stale lock behind. A lock is named by the bus's
identity, not its spelling: a serial port by its resolved device path (a symlink and the
port it names are one lock), a TCP bus by the address its host resolves to. The in-process
``sim`` rig belongs to one process and takes no lock.

What a host lock cannot do: exclude a controller on *another* host sharing a Modbus TCP
gateway. The register map (v1) has no owner register, so the nodes cannot refuse a foreign
commit; such an interleaving is detected, not prevented — after the commit every node's
targets are read back and compared with what was commanded (``took other targets than
commanded``). A serial line has one host.
"""

from __future__ import annotations

import datetime as dt
import errno
import fcntl
import os
import re
import socket
import tempfile
import threading
from collections.abc import Iterator
from contextlib import AbstractContextManager, ExitStack, contextmanager
from pathlib import Path

from rig.devices import parse_url
from rig.errors import BusError


class BusBusy(BusError):
    """Another controller holds the lock of a bus this apply needs; nothing was sent."""


def lock_dir() -> Path:
    """Where the lock files live: ``$LAMPRIG_LOCK_DIR`` or ``<tmp>/lamprig-locks``."""
    return Path(os.environ.get("LAMPRIG_LOCK_DIR")
                or Path(tempfile.gettempdir()) / "lamprig-locks")


def bus_identity(url: str) -> str | None:
    """The name of a bus's lock (the same bus spelled two ways gives one name), or None
    for the in-process simulated rig."""
    u = parse_url(url)
    if u.scheme == "sim":
        return None
    if u.scheme == "modbus-tcp":
        host, port = u.host_port
        try:
            host = socket.getaddrinfo(host.strip("[]"), port, type=socket.SOCK_STREAM)[0][4][0]
        except (OSError, UnicodeError):
            pass  # opening the bus will say what is wrong with it
        target = f"{host}:{port}"
    elif u.scheme in ("sacn", "artnet"):  # one controller per universe and destination
        target = f"{u.target}_u{u.options.get('universe', 1 if u.scheme == 'sacn' else 0)}"
    else:
        target = os.path.realpath(u.target)
    return u.scheme + "_" + re.sub(r"[^A-Za-z0-9.:-]+", "_", target).strip("_")


#: the bus locks a session of this thread holds (:func:`session_locks`)
_session = threading.local()


def _held() -> frozenset[str]:
    return getattr(_session, "names", frozenset())


def _plain() -> frozenset[str]:
    """The locks this thread holds by :func:`bus_locks` (outside a session)."""
    return getattr(_session, "plain", frozenset())


@contextmanager
def bus_locks(urls: list[str], what: str = "rig apply", *, session: bool = False
              ) -> Iterator[None]:
    """Hold the lock of every bus in ``urls`` for the block; BusBusy if one is held. A
    lock that a session of the same thread already holds (:func:`session_locks`) is not
    taken again; ``what`` names the holder in the lock file (for the refused one's
    message). With ``session`` the block is a session (:func:`session_locks`): a lock this
    thread holds by an enclosing block is not taken again either, and inside it every
    lock of ``urls`` counts as the session's."""
    held = _held()
    skip = held | _plain() if session else held
    by_name: dict[str, str] = {}
    for url in urls:
        name = bus_identity(url)
        if name is not None and name not in skip:
            by_name.setdefault(name, url)
    ours = {n for n in map(bus_identity, urls) if n is not None} - held if session else set()
    with ExitStack() as stack:
        for name in sorted(by_name):  # one order for everyone: no deadlock, no waiting
            stack.enter_context(_lock(name, by_name[name], what))
        mine = frozenset(by_name) - _plain()
        _session.plain = _plain() | mine
        _session.names = _held() | ours
        try:
            yield
        finally:
            _session.names = _held() - ours
            _session.plain = _plain() - mine


def session_locks(urls: list[str], what: str) -> AbstractContextManager[None]:
    """Hold the locks of ``urls`` for a whole session of one controller that works the rig
    in turns — a calibration's measurement, a closed loop: an apply, then sensor reads on
    the same lines, then the next apply. Inside the block :func:`bus_locks` on this thread
    leaves them be (the session's applies go through), while any other controller — another
    process, or another thread of this one — is refused (BusBusy) until the session ends.
    Sessions nest: an inner one takes only what this thread does not hold yet (by an outer
    session, or by a :func:`bus_locks` block it runs in)."""
    return bus_locks(urls, what, session=True)


@contextmanager
def _lock(name: str, url: str, what: str) -> Iterator[None]:
    d = lock_dir()
    try:
        if not d.is_dir():
            d.mkdir(parents=True, exist_ok=True)
            os.chmod(d, 0o1777)  # every user's controller shares the host's locks
        fd = os.open(d / f"{name}.lock", os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
    except OSError as exc:
        raise BusError(f"cannot create the lock of bus '{url}' in {d}: "
                       f"{exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            raise BusBusy(f"bus '{url}' is in use by another controller ({_holder(fd)}); "
                          "nothing was sent") from None
        os.ftruncate(fd, 0)
        since = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}, {what}, since {since}\n"
                  .encode(), 0)
        yield
    finally:
        os.close(fd)  # closing drops the lock


def _holder(fd: int) -> str:
    try:
        return os.pread(fd, 200, 0).decode(errors="replace").strip() or "holder unknown"
    except OSError:
        return "holder unknown"
