"""Simulated lamp nodes behind a real pymodbus TCP server on loopback.

The pymodbus server does the protocol; our :class:`NodeContext` routes its datastore calls
to the :class:`rig.sim.node.LampNode` objects (unknown unit ids stay silent, as on a real
line) and applies their :class:`rig.sim.faults.Faults`: exceptions, delays, dropped replies
(``trace_packet`` returns nothing to send) and disconnects (the server closes the client's
connection). CRC faults do not exist on TCP.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Sequence

from pymodbus.constants import ExcCodes
from pymodbus.datastore import ModbusServerContext
from pymodbus.exceptions import NoSuchIdException
from pymodbus.server import ModbusTcpServer

from rig.sim.node import LampNode, ModbusException

logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


class NodeContext(ModbusServerContext):
    """A pymodbus server context whose devices are simulated lamp nodes.

    It takes the "own datastore" path of pymodbus 3.16's server (``old_simulator``), so no
    deprecated data blocks are built.
    """

    def __init__(self, nodes: dict[int, LampNode]) -> None:  # noqa: D107 (no super init)
        self.nodes = nodes
        self.old_simulator = True
        self.simdevices = []
        self._devices = {}
        self.pending: dict[int, str] = {}

    def _node(self, device_id: int) -> LampNode:
        node = self.nodes.get(device_id)
        if node is None:
            raise NoSuchIdException(f"no unit {device_id}")
        return node

    async def _pre(self, node: LampNode) -> ExcCodes | None:
        verdict = self.pending.pop(node.unit, "ok")
        if verdict == "silent":  # lost on the way: not acted on; the reply is suppressed
            self.pending[node.unit] = "silent"
            return ExcCodes.DEVICE_FAILURE
        if delay := node.faults.reply_delay():
            await asyncio.sleep(delay)
        if verdict == "exception":
            return ExcCodes(node.faults.exception or 4)
        return None

    async def async_getValues(self, device_id: int, func_code: int, address: int,
                              count: int = 1) -> list[int] | ExcCodes:
        node = self._node(device_id)
        if (exc := await self._pre(node)) is not None:
            return exc
        try:
            if func_code == 4:
                return node.read_input(address, count)
            return node.read_holding(address, count)
        except ModbusException as e:
            return ExcCodes(e.code)

    async def async_setValues(self, device_id: int, func_code: int, address: int,
                              values: Sequence[int] | Sequence[bool]) -> ExcCodes | None:
        node = self._node(device_id)
        if (exc := await self._pre(node)) is not None:
            return exc
        if func_code not in (6, 16):
            return ExcCodes.ILLEGAL_FUNCTION
        try:
            node.write_holding(address, [int(v) for v in values])
        except ModbusException as e:
            return ExcCodes(e.code)
        if func_code == 6:  # pymodbus reads the register back for the echo: no fault twice
            self.pending[node.unit] = "ok"
        return None

    def device_ids(self) -> list[int]:
        return list(self.nodes)


class TcpNodeServer:
    """Run the pymodbus TCP server for ``nodes`` in a background thread on host:port."""

    def __init__(self, nodes: dict[int, LampNode], host: str = "127.0.0.1", port: int = 0
                 ) -> None:
        self.nodes, self.host, self.port = nodes, host, port
        self.context = NodeContext(nodes)
        self.loop = asyncio.new_event_loop()
        self.server: ModbusTcpServer | None = None
        self._thread = threading.Thread(target=self.loop.run_forever, name="tcp-sim",
                                        daemon=True)
        self._current_unit = 0

    # fault hooks -----------------------------------------------------------------------
    def _trace_pdu(self, sending: bool, pdu):  # noqa: ANN001
        if not sending:
            node = self.nodes.get(pdu.dev_id)
            self._current_unit = pdu.dev_id
            if node is not None:
                verdict = node.faults.on_request(pdu.function_code)
                node.frame_received()
                if verdict == "silent" and node.faults.disconnected:
                    self.loop.call_soon(self._drop_connections)
                self.context.pending[node.unit] = verdict
        return pdu

    def _trace_packet(self, sending: bool, data: bytes) -> bytes:
        if sending:
            node = self.nodes.get(self._current_unit)
            if node is not None:
                verdict = self.context.pending.pop(node.unit, "ok")
                if verdict == "silent" or node.faults.on_reply() == "drop":
                    return b""
        return data

    def _drop_connections(self) -> None:
        if self.server is not None:
            for conn in list(self.server.active_connections.values()):
                conn.close()

    # lifecycle -------------------------------------------------------------------------
    def start(self) -> TcpNodeServer:
        self._thread.start()
        fut = asyncio.run_coroutine_threadsafe(self._start(), self.loop)
        fut.result(5.0)
        return self

    async def _start(self) -> None:
        self.server = ModbusTcpServer(self.context, address=(self.host, self.port),
                                      ignore_missing_devices=True,
                                      trace_pdu=self._trace_pdu,
                                      trace_packet=self._trace_packet)
        await self.server.serve_forever(background=True)
        if self.port == 0:
            self.port = self.server.transport.sockets[0].getsockname()[1]

    def stop(self) -> None:
        if self.server is not None:
            fut = asyncio.run_coroutine_threadsafe(self.server.shutdown(), self.loop)
            try:
                fut.result(5.0)
            except Exception:  # noqa: BLE001 - shutting down anyway
                pass
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(5.0)

    @property
    def url(self) -> str:
        return f"modbus-tcp:{self.host}:{self.port}"

    def __enter__(self) -> TcpNodeServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
