"""Starting `rig serve` and `rig sim` as subprocesses on free loopback ports, for tests.

One way for the whole suite: the child is ready when it has *said* so (serve prints
``console at URL`` once its socket listens; sim prints its ``TCP`` / ``PTY`` / ``RTU`` /
``DMX`` / ``SACN`` / ``ARTNET`` / ``CONTROL`` lines only once every listener is up), read by
a thread with a generous deadline, never a sleep. Every child is stopped: by ``stop()``, by
leaving its ``with`` block, when it fails to start, and at the latest when the test process
exits (an ``atexit`` sweep kills any still running), so a failing test leaves nothing behind.

stderr goes to a file (``err_path``), not a pipe: a chatty child never blocks on a full pipe,
and the text is there to quote when something goes wrong.
"""

from __future__ import annotations

import atexit
import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
START_S = 180.0  # [s] a loaded machine imports the twin, pymodbus and FastAPI slowly
WAIT_S = 60.0  # [s] one request, one reply line, one stop

_LIVE: set[RigProcess] = set()


class RigProcess:
    """`python -m rig.cli ARGV` with stdout read line by line into a queue by a thread.

    ``env`` adds to (or, with value None, removes from) the inherited environment; the
    repository is always first on PYTHONPATH, so the child runs this checkout's code."""

    def __init__(self, argv: list[str], *, env: dict[str, str | None] | None = None,
                 tmp: Path | None = None, cwd: Path = REPO) -> None:
        full = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]), PYTHONUNBUFFERED="1")
        for k, v in (env or {}).items():
            if v is None:
                full.pop(k, None)
            else:
                full[k] = v
        where = Path(tmp) if tmp is not None else Path(tempfile.gettempdir())
        self.argv = [sys.executable, "-m", "rig.cli", *argv]
        self.err_path = where / f"rig-{argv[0]}-{os.getpid()}-{time.monotonic_ns()}.err"
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []  # every stdout line taken so far, for error messages
        with open(self.err_path, "w") as err:
            self.proc = subprocess.Popen(self.argv, stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=err, text=True,
                                         cwd=cwd, env=full)
        _LIVE.add(self)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)  # end of output: the child closed stdout (exited)

    @property
    def stderr(self) -> str:
        try:
            return self.err_path.read_text()
        except OSError:
            return ""

    def line(self, prefix: str = "", timeout: float = WAIT_S) -> str:
        """The next stdout line that starts with ``prefix`` (others are skipped, kept in
        ``seen``); AssertionError naming what was seen when none comes in ``timeout`` [s]
        or the child exits first."""
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(self._why(f"no line starting {prefix!r} in {timeout} s"))
            try:
                got = self.lines.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if got is None:
                self.lines.put(None)  # stay at the end for the next caller
                self.proc.wait(WAIT_S)
                raise AssertionError(self._why(f"exited with {self.proc.returncode} before "
                                               f"a line starting {prefix!r}"))
            self.seen.append(got)
            if got.startswith(prefix):
                return got

    def say(self, text: str, timeout: float = WAIT_S) -> str:
        """Write one command line to the child's stdin; its next stdout line."""
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()
        return self.line("", timeout).strip()

    def _why(self, what: str) -> str:
        return (f"`{' '.join(self.argv[2:])}` {what}; stdout so far: {self.seen[-20:]!r}; "
                f"stderr: {self.stderr[-3000:]}")

    def stop(self, sig: int = signal.SIGINT, timeout: float = WAIT_S) -> tuple[int, str, str]:
        """Send ``sig`` (kill after ``timeout`` [s]); (exit status, the stdout lines not
        yet taken, stderr). Safe to call twice."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        _LIVE.discard(self)
        rest = []
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:  # the reader drains stdout to its end marker
            try:
                got = self.lines.get(timeout=0.5)
            except queue.Empty:
                continue
            if got is None:
                self.lines.put(None)
                break
            rest.append(got)
        if self.proc.stdin and not self.proc.stdin.closed:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        return self.proc.returncode, "".join(x + "\n" for x in rest), self.stderr

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        _LIVE.discard(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def announced_count(listen: list[str], control: bool) -> int:
    """How many lines `rig sim` prints once it serves: two for ``modbus-rtu:pty`` (PTY,
    RTU), one per other --listen, one for --control."""
    return sum(2 if u == "modbus-rtu:pty" else 1 for u in listen) + int(control)


class RigSim(RigProcess):
    """`rig sim CONFIG --listen URL... ARGS...`, ready once it has announced every listener.

    ``where`` maps each announced line's first word to its second (``"TCP"`` →
    ``"modbus-tcp:127.0.0.1:PORT"``, ``"PTY"`` → ``"/dev/pts/N"``, ``"RTU"`` →
    ``"modbus-rtu:/dev/pts/N?baud=..."``, ``"DMX"``, ``"SACN"``, ``"ARTNET"``, ``"CONTROL"``
    → its URL); ``announced`` holds the whole lines in order."""

    def __init__(self, config: str | Path, *listen: str, args: tuple[str, ...] = (),
                 env: dict[str, str | None] | None = None, tmp: Path | None = None,
                 cwd: Path = REPO) -> None:
        argv = ["sim", str(config)]
        for u in listen:
            argv += ["--listen", u]
        super().__init__([*argv, *args], env=env, tmp=tmp, cwd=cwd)
        n = announced_count(list(listen), "--control" in args)
        try:
            self.announced = [self.line("", START_S) for _ in range(n)]
        except BaseException:
            self.kill()
            raise
        self.where = {ln.split()[0]: ln.split()[1] for ln in self.announced}


class RigServe(RigProcess):
    """`rig serve ARGS --listen 127.0.0.1:0`, ready once it prints ``console at URL``;
    ``url`` without the token query. Its state and locks stay in ``tmp``."""

    def __init__(self, args: list[str], tmp: Path, token: str | None = None,
                 env: dict[str, str | None] | None = None) -> None:
        tmp = Path(tmp)
        base = {"LAMPRIG_STATE_DIR": str(tmp / "state"), "LAMPRIG_LOCK_DIR": str(tmp / "locks")}
        super().__init__(["serve", *args, "--listen", "127.0.0.1:0"],
                         env={**base, **(env or {})}, tmp=tmp)
        self.token = token
        try:
            self.first_line = self.line("", START_S)
            if "console at" not in self.first_line:
                raise AssertionError(self._why("did not start"))
        except BaseException:
            self.kill()
            raise
        self.url = self.first_line.split("console at ")[1].split()[0].split("?")[0].rstrip("/")

    def request(self, method: str, path: str, body: Any = None, token: str | None = None,
                ) -> tuple[int, Any]:
        """(status, JSON body, else the raw bytes) of one request, with the server's token
        unless ``token`` is given."""
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        tok = self.token if token is None else token
        if tok:
            req.add_header("Authorization", f"Bearer {tok}")
        try:
            with urllib.request.urlopen(req, timeout=WAIT_S) as r:
                raw, status = r.read(), r.status
        except urllib.error.HTTPError as exc:
            raw, status = exc.read(), exc.code
        try:
            return status, json.loads(raw)
        except ValueError:
            return status, raw

    def ok(self, method: str, path: str, body: Any = None) -> Any:
        """The JSON answer of a request that must succeed (status 200)."""
        status, got = self.request(method, path, body)
        assert status == 200, (status, got)
        return got


@atexit.register
def _sweep() -> None:
    """The last resort: no child outlives the test process."""
    for p in list(_LIVE):
        p.kill()
