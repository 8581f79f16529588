"""``lampnode-sim --eeprom PATH`` keeps its settings image only in a regular file.

A symbolic link, a FIFO, a device node or a directory at PATH is refused at start-up with
one line on stderr and a non-zero exit, and left exactly as it was (a FIFO must not hang
start-up). A save writes a temporary file in PATH's directory and renames it over PATH; if
PATH has meanwhile become something else than a regular file, the save is refused
(exception 04) and PATH is not replaced.
"""

from __future__ import annotations

import os
import stat
import subprocess

import pytest

from tests.firmware.lampnode_hil import HR, SIM

pytestmark = pytest.mark.skipif(not SIM.exists(), reason="firmware/build/lampnode-sim not built")

SAVE = 0b100  # control bit2: save settings


def start_refused(path) -> str:
    """Run the simulator on PATH; it must exit non-zero at once with one stderr line."""
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0")
    p = subprocess.run([str(SIM), "--unit", "1", "--eeprom", str(path)], env=env,
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=10)
    assert p.returncode != 0
    assert not p.stdout  # no PTY line: it never started
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert str(path) in lines[0]
    return lines[0]


def test_symlink_refused_and_kept(tmp_path):
    target = tmp_path / "real.eeprom"
    target.write_bytes(b"precious")
    link = tmp_path / "link.eeprom"
    link.symlink_to(target)
    assert "symbolic link" in start_refused(link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes() == b"precious"


def test_fifo_refused_without_hanging(tmp_path):
    fifo = tmp_path / "fifo.eeprom"
    os.mkfifo(fifo)
    assert "FIFO" in start_refused(fifo)  # the timeout above would catch a hang
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_device_node_refused_and_kept(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("creating a device node needs root")
    dev = tmp_path / "null.eeprom"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o600, os.makedev(1, 3))  # /dev/null's numbers
    except PermissionError:
        pytest.skip("no CAP_MKNOD here")
    assert "character device" in start_refused(dev)
    st = os.lstat(dev)
    assert stat.S_ISCHR(st.st_mode) and st.st_rdev == os.makedev(1, 3)


def test_directory_and_missing_directory_refused(tmp_path):
    assert "directory" in start_refused(tmp_path)
    assert "no such directory" in start_refused(tmp_path / "absent" / "node.eeprom")
    assert not (tmp_path / "absent").exists()


def test_new_file_written_whole_through_a_temporary(start_sim, tmp_path):
    image = tmp_path / "node.eeprom"
    sim = start_sim("--eeprom", str(image))
    sim.write("control", SAVE)
    assert stat.S_ISREG(os.lstat(image).st_mode)
    data = image.read_bytes()
    assert data[:2] == b"LN" and len(data) == 256  # magic; the whole host EEPROM
    assert sorted(os.listdir(tmp_path)) == ["node.eeprom"]  # no temporary file left


def test_save_refused_when_path_became_a_symlink(start_sim, tmp_path):
    image = tmp_path / "node.eeprom"
    sim = start_sim("--eeprom", str(image))
    if sim.mcu:
        pytest.skip("the emulated MCU saves through QEMU's semihosting, which has no lstat: a "
                    "link planted after start-up is replaced by the save, not followed")
    victim = tmp_path / "victim"
    victim.write_bytes(b"not an eeprom")
    image.symlink_to(victim)  # planted after start-up
    resp = sim.client.write_register(HR["control"], SAVE, device_id=sim.unit)
    assert resp.isError() and resp.exception_code == 4  # device failure: not saved
    assert image.is_symlink() and victim.read_bytes() == b"not an eeprom"
    assert sorted(os.listdir(tmp_path)) == ["node.eeprom", "victim"]
