"""`rig nodes artnet:HOST` (ArtPoll discovery) as a user runs it: a subprocess against the
simulated Art-Net node of `rig sim --listen artnet:127.0.0.1:0`, loopback only."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.netdmx.conftest import free_udp_port, write_config
from tests.support.servers import REPO, WAIT_S, RigSim

# Port-Address by hand: Net 1, Sub-Net 2, Universe 3 → 1·256 + 2·16 + 3 = 291
NET, SUB, UNI = 1, 2, 3
PORT_ADDRESS = 291


def _nodes(*argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))
    return subprocess.run([sys.executable, "-m", "rig.cli", "nodes", *argv], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=WAIT_S * 3)


def test_rig_nodes_lists_the_simulated_node_with_its_name_and_port_address(tmp_path):
    cfg = write_config(tmp_path, "sacn:127.0.0.1?universe=7",
                       f"artnet:127.0.0.1?universe={PORT_ADDRESS}")
    with RigSim(cfg, "artnet:127.0.0.1:0") as sim:
        (line,) = sim.announced
        aport = int(line.split()[1].rsplit(":", 1)[1])
        text = _nodes(f"artnet:127.0.0.1:{aport}?timeout=5")
        assert text.returncode == 0, text.stderr
        (out,) = text.stdout.splitlines()
        assert out.startswith(f"127.0.0.1:{aport}  'lamprig sim'  "
                              "'lamprig simulated Art-Net node'")
        assert out.endswith(f"Port-Addresses {PORT_ADDRESS} "
                            f"(net {NET} sub-net {SUB} universe {UNI})")
        js = _nodes(f"artnet:127.0.0.1:{aport}?timeout=5", "--json")
        assert js.returncode == 0, js.stderr
        assert json.loads(js.stdout) == [
            {"ip": "127.0.0.1", "port": aport, "short_name": "lamprig sim",
             "long_name": "lamprig simulated Art-Net node",
             "port_addresses": [PORT_ADDRESS]}]


def test_rig_nodes_says_when_nobody_answers():
    port = free_udp_port()
    r = _nodes(f"artnet:127.0.0.1:{port}?timeout=0.5")
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.strip() == "rig: no Art-Net nodes answered within 0.5 s"
    r = _nodes(f"artnet:127.0.0.1:{port}?timeout=0.5", "--json")
    assert r.returncode == 1 and json.loads(r.stdout) == []


def test_rig_nodes_refuses_a_bad_url_in_one_line():
    for url, why in [("sacn:127.0.0.1", "must be artnet:HOST"),
                     ("artnet:127.0.0.1?timeout=soon", "option 'timeout' must be a number"),
                     ("artnet:127.0.0.1?timeout=0", "option 'timeout' must be in"),
                     ("artnet:127.0.0.1?universe=1", "unknown option 'universe'"),
                     ("artnet:127.0.0.1:70000", "artnet needs a host[:port]")]:
        r = _nodes(url)
        assert r.returncode == 2, (url, r.stderr)
        assert r.stderr.startswith(f"rig: error: URL '{url}': ") and why in r.stderr, url
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
