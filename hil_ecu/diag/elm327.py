"""An ELM327 (v1.5) emulator: AT commands on a pty or TCP socket, OBD/UDS requests on the CAN bus.

Three layers, as in the chip:

* :class:`ElmInterpreter` — the command line: echo, line feeds, headers, spaces, protocol, header,
  timeouts, the repeat-on-bare-CR rule and the ELM's output format. Pure apart from the bridge.
* :class:`CanBridge` — the tester node: sends a single frame (with CAF1 the ELM adds the PCI and
  pads to 8 bytes), answers each first frame with a flow control (BS 0, STmin 0) to the responder's
  request ID (0x7E8 → 0x7E0, 0x18DAF110 → 0x18DA10F1), and collects every responder's frames until
  the expected count (``010C1``) or the response timeout. NRC 0x78 frames are swallowed and extend
  the wait, like the chip does.
* :class:`Elm327Emulator` — a pty (pyserial-compatible: python-OBD opens the slave path) or a
  loopback TCP server (like WiFi adapters on port 35000).

Timing: ``ATST hh`` sets the response timeout to hh × 4.096 ms (default 0x32 ≈ 205 ms). With
adaptive timing (``ATAT1``/``ATAT2``, the default) the wait for further responders after the first
answer shrinks to three times the observed latency (at least 30 ms), so a query with no frame count
costs a few tens of milliseconds instead of the full timeout.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import select
import socket
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType

import can

from hil_ecu.diag.addresses import FUNCTIONAL_ID_11BIT, FUNCTIONAL_ID_29BIT
from hil_ecu.diag.errors import DiagError

LOG = logging.getLogger(__name__)

VERSION = "ELM327 v1.5"
DEVICE_DESCRIPTION = "OBDII to RS232 Interpreter"
DEVICE_ID = "HIL-ECU ELM327"
PENDING_WAIT_S = 5.0
MIN_QUIET_GAP_S = 0.03
PROTOCOLS = {
    "6": ("ISO 15765-4 (CAN 11/500)", False),
    "7": ("ISO 15765-4 (CAN 29/500)", True),
    "8": ("ISO 15765-4 (CAN 11/250)", False),
    "9": ("ISO 15765-4 (CAN 29/250)", True),
}


def _is_response_id(arbitration_id: int, extended: bool) -> bool:
    if extended:
        return arbitration_id & 0xFFFFFF00 == 0x18DAF100
    return 0x7E8 <= arbitration_id <= 0x7EF


def _flow_control_target(arbitration_id: int, extended: bool) -> int:
    if extended:
        return 0x18DA00F1 | ((arbitration_id & 0xFF) << 8)
    return arbitration_id - 8


class CanBridge:
    """The ELM's CAN side: one request out, every responder's frames back."""

    def __init__(self, bus: can.BusABC, notifier: can.Notifier | None = None) -> None:
        self.bus = bus
        self._given_notifier = notifier
        self._notifier: can.Notifier | None = None
        self._frames: queue.Queue[can.Message] = queue.Queue()
        self._extended = False
        self._listening = False
        self._lock = threading.Lock()

    def start(self) -> None:
        self._notifier = self._given_notifier or can.Notifier(self.bus, [], timeout=0.05)
        self._notifier.add_listener(self._on_frame)

    def stop(self) -> None:
        if self._notifier is None:
            return
        with contextlib.suppress(ValueError):
            self._notifier.remove_listener(self._on_frame)
        if self._given_notifier is None:
            self._notifier.stop()
        self._notifier = None

    def _on_frame(self, msg: can.Message) -> None:
        if not self._listening or msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id != self._extended:
            return
        if not _is_response_id(msg.arbitration_id, msg.is_extended_id) or not msg.data:
            return
        if msg.data[0] >> 4 == 0x1:
            fc = can.Message(
                arbitration_id=_flow_control_target(msg.arbitration_id, msg.is_extended_id),
                is_extended_id=msg.is_extended_id,
                data=bytes([0x30, 0x00, 0x00, 0, 0, 0, 0, 0]),
            )
            with contextlib.suppress(can.CanError):
                self.bus.send(fc)
        self._frames.put(msg)

    def transact(
        self,
        header: int,
        extended: bool,
        frame_data: bytes,
        *,
        expected_frames: int | None,
        timeout_s: float,
        adaptive: bool,
    ) -> list[can.Message]:
        """Send one frame and return the response frames (SF, FF, CF) in arrival order."""
        with self._lock:
            self._extended = extended
            while not self._frames.empty():
                self._frames.get_nowait()
            self._listening = True
            try:
                return self._collect(header, extended, frame_data, expected_frames, timeout_s, adaptive)
            finally:
                self._listening = False

    def _collect(self, header, extended, frame_data, expected_frames, timeout_s, adaptive) -> list[can.Message]:
        sent_at = time.monotonic()
        try:
            self.bus.send(can.Message(arbitration_id=header, is_extended_id=extended, data=frame_data))
        except can.CanError as exc:
            raise DiagError(f"CAN send failed: {exc}") from exc
        frames: list[can.Message] = []
        remaining: dict[int, int] = {}  # responder → bytes still expected of its multi-frame answer
        deadline = sent_at + timeout_s
        quiet_gap = timeout_s
        while True:
            now = time.monotonic()
            wait = deadline - now
            if wait <= 0:
                break
            try:
                msg = self._frames.get(timeout=wait)
            except queue.Empty:
                break
            arrived = time.monotonic()
            data = bytes(msg.data)
            kind = data[0] >> 4
            if kind == 0x0:
                length = data[0] & 0x0F
                if length == 3 and data[1] == 0x7F and data[3] == 0x78:
                    deadline = arrived + PENDING_WAIT_S
                    continue
            elif kind == 0x1:
                remaining[msg.arbitration_id] = (((data[0] & 0x0F) << 8) | data[1]) - 6
            elif kind == 0x2:
                remaining[msg.arbitration_id] = remaining.get(msg.arbitration_id, 0) - 7
            else:
                continue
            frames.append(msg)
            if not frames[:-1]:
                latency = arrived - sent_at
                quiet_gap = min(timeout_s, max(MIN_QUIET_GAP_S, 3 * latency)) if adaptive else timeout_s
            if expected_frames is not None and len(frames) >= expected_frames:
                break
            in_progress = any(v > 0 for v in remaining.values())
            deadline = arrived + (timeout_s if in_progress else quiet_gap)
        return frames


@dataclass
class _Settings:
    echo: bool = True
    linefeeds: bool = False
    headers: bool = False
    spaces: bool = True
    caf: bool = True
    adaptive: int = 1
    timeout_code: int = 0x32
    protocol: str = "0"
    resolved: str | None = None
    header: int | None = None
    priority: int = 0x18


class ElmInterpreter:
    """Command line of one ELM327 session (one pty or TCP connection)."""

    def __init__(self, bridge: CanBridge | None, voltage_fn: Callable[[], float] | None = None) -> None:
        self.bridge = bridge
        self.voltage_fn = voltage_fn
        self.settings = _Settings()
        self._buffer = bytearray()
        self._last = ""

    # -- byte stream --------------------------------------------------------------------------
    def feed(self, data: bytes) -> bytes:
        """Bytes from the host in, bytes for the host out (complete answers with prompt)."""
        out = bytearray()
        for byte in data:
            if byte == 0x0D:
                line = self._buffer.decode("ascii", errors="replace")
                self._buffer.clear()
                out += self.execute_line(line)
            elif byte == 0x0A or byte == 0x00:
                continue
            elif len(self._buffer) < 256:
                self._buffer.append(byte)
        return bytes(out)

    def execute_line(self, line: str) -> bytes:
        s = self.settings
        echo = (line + "\r") if s.echo else ""
        command = "".join(ch for ch in line if not ch.isspace()).upper()
        if not command:
            command = self._last
        lines = self.execute(command) if command else []
        eol = "\r\n" if s.linefeeds else "\r"
        body = "".join(f"{text}{eol}" for text in lines)
        return (echo + body + eol + ">").encode("latin-1", errors="replace")

    # -- commands -----------------------------------------------------------------------------
    def execute(self, command: str) -> list[str]:
        if command.startswith("AT"):
            return self._at(command[2:])
        self._last = command
        return self._obd(command)

    def _at(self, cmd: str) -> list[str]:
        s = self.settings
        flags = {"E": "echo", "L": "linefeeds", "H": "headers", "S": "spaces", "CAF": "caf"}
        for prefix, attr in flags.items():
            if cmd in (f"{prefix}0", f"{prefix}1"):
                setattr(s, attr, cmd.endswith("1"))
                return ["OK"]
        if cmd in ("Z", "WS"):
            self.settings = _Settings()
            self._last = ""
            return ["", VERSION]
        if cmd == "D":
            echo = s.echo
            self.settings = _Settings(echo=echo)
            return ["OK"]
        if cmd == "I":
            return [VERSION]
        if cmd == "@1":
            return [DEVICE_DESCRIPTION]
        if cmd == "@2":
            return [DEVICE_ID]
        if cmd == "RV":
            return [f"{self._voltage():.1f}V"]
        if cmd in ("DP", "DPN"):
            return [self._describe_protocol(numeric=cmd == "DPN")]
        if cmd[:2] in ("SP", "TP"):
            proto = cmd[2:]
            proto = proto[1:] if proto.startswith("A") and len(proto) == 2 else proto
            if proto == "0" or proto in PROTOCOLS:
                s.protocol, s.resolved = proto, (None if proto == "0" else proto)
                return ["OK"]
            return ["?"]
        if cmd.startswith("AT") and cmd[2:] in ("0", "1", "2"):
            s.adaptive = int(cmd[2:])
            return ["OK"]
        if cmd.startswith("ST") and len(cmd) == 4 and _is_hex(cmd[2:]):
            s.timeout_code = int(cmd[2:], 16) or 0x32
            return ["OK"]
        if cmd.startswith("SH") and len(cmd[2:]) in (3, 6, 8) and _is_hex(cmd[2:]):
            value = cmd[2:]
            s.header = int(value, 16) if len(value) != 6 else (s.priority << 24) | int(value, 16)
            return ["OK"]
        if cmd.startswith("CP") and len(cmd) == 4 and _is_hex(cmd[2:]):
            s.priority = int(cmd[2:], 16) & 0x1F
            return ["OK"]
        if cmd in ("M0", "M1", "AL", "NL", "R0", "R1", "PC", "LP", "BI", "AR", "V0", "V1", "KW0", "KW1", "CFC0", "CFC1", "FCSM0", "FCSM1"):
            return ["OK"]
        if cmd.startswith(("CRA", "CF", "CM", "FC")):
            return ["OK"]
        return ["?"]

    def _voltage(self) -> float:
        if self.voltage_fn is None:
            return 12.0
        try:
            return float(self.voltage_fn())
        except Exception:
            return 0.0

    def _describe_protocol(self, numeric: bool) -> str:
        s = self.settings
        if s.protocol == "0":
            number = s.resolved or "6"
            return f"A{number}" if numeric else f"AUTO, {PROTOCOLS[number][0]}"
        return s.protocol if numeric else PROTOCOLS[s.protocol][0]

    def _obd(self, command: str) -> list[str]:
        if not _is_hex(command) or len(command) < 2:
            return ["?"]
        expected: int | None = None
        if len(command) % 2:
            expected = int(command[-1], 16) or None
            command = command[:-1]
        data = bytes.fromhex(command)
        s = self.settings
        if len(data) > 7 or (not s.caf and len(data) > 8):
            return ["?"]
        if self.bridge is None:
            return ["NO DATA"]
        if s.resolved is None:
            # protocol search, as the chip does it: 0100 on each CAN protocol until one answers
            for proto in ("6", "7"):
                probe = self._request(proto, b"\x01\x00", expected if data == b"\x01\x00" else None)
                if probe:
                    s.resolved = proto
                    if data == b"\x01\x00":
                        return self._format(probe, PROTOCOLS[proto][1])
                    break
            else:
                return ["UNABLE TO CONNECT"]
        frames = self._request(s.resolved, data, expected)
        return self._format(frames, PROTOCOLS[s.resolved][1]) if frames else ["NO DATA"]

    def _request(self, proto: str, data: bytes, expected: int | None) -> list[can.Message]:
        s = self.settings
        extended = PROTOCOLS[proto][1]
        header = s.header if s.header is not None else (FUNCTIONAL_ID_29BIT if extended else FUNCTIONAL_ID_11BIT)
        if extended != (header > 0x7FF):
            header = FUNCTIONAL_ID_29BIT if extended else FUNCTIONAL_ID_11BIT
        frame = (bytes([len(data)]) + data if s.caf else data).ljust(8, b"\x00")
        assert self.bridge is not None
        return self.bridge.transact(
            header, extended, frame, expected_frames=expected,
            timeout_s=s.timeout_code * 4.096e-3, adaptive=s.adaptive > 0,
        )

    def _format(self, frames: list[can.Message], extended: bool) -> list[str]:
        s = self.settings
        sep = " " if s.spaces else ""

        def hexs(data: bytes) -> str:
            return sep.join(f"{b:02X}" for b in data)

        def head(msg: can.Message) -> str:
            if extended:
                return hexs(msg.arbitration_id.to_bytes(4, "big")) + sep
            return f"{msg.arbitration_id:03X}{sep}"

        lines: list[str] = []
        for msg in frames:
            data = bytes(msg.data)
            kind = data[0] >> 4
            if s.headers or not s.caf:
                shown = data[: 1 + (data[0] & 0x0F)] if kind == 0 and s.caf else data
                lines.append((head(msg) if s.headers else "") + hexs(shown))
            elif kind == 0:
                lines.append(hexs(data[1 : 1 + (data[0] & 0x0F)]))
            elif kind == 1:
                lines.append(f"{((data[0] & 0x0F) << 8) | data[1]:03X}")
                lines.append(f"0:{sep}" + hexs(data[2:]))
            else:
                lines.append(f"{data[0] & 0x0F:X}:{sep}" + hexs(data[1:]))
        return lines


def _is_hex(text: str) -> bool:
    return bool(text) and all(c in "0123456789ABCDEF" for c in text.upper())


class Elm327Emulator:
    """The ELM327 on a pty and/or a loopback TCP port, bridged to ``bus``."""

    def __init__(self, bus: can.BusABC, *, voltage_fn: Callable[[], float] | None = None, notifier: can.Notifier | None = None) -> None:
        self.bridge = CanBridge(bus, notifier)
        self.voltage_fn = voltage_fn
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._fds: list[int] = []
        self._sockets: list[socket.socket] = []
        self._started = False
        self.pty_path: str | None = None
        self.tcp_address: tuple[str, int] | None = None

    def _ensure_started(self) -> None:
        if not self._started:
            self.bridge.start()
            self._started = True

    def open_pty(self) -> str:
        """Create a pseudo-terminal; python-OBD / pyserial open the returned slave path."""
        self._ensure_started()
        master, slave = os.openpty()
        tty.setraw(slave)
        self._fds += [master, slave]
        self.pty_path = os.ttyname(slave)
        self._spawn(self._serve_fd, master, name="elm327-pty")
        return self.pty_path

    def serve_tcp(self, host: str = "127.0.0.1", port: int = 35000) -> tuple[str, int]:
        """Listen on ``host:port`` (loopback by default), one ELM session per connection."""
        self._ensure_started()
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind((host, port))
        except OSError as exc:
            server.close()
            raise DiagError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        server.listen(2)
        self._sockets.append(server)
        self.tcp_address = server.getsockname()[:2]
        self._spawn(self._accept_loop, server, name="elm327-tcp")
        return self.tcp_address

    def _spawn(self, target: Callable, *args: object, name: str) -> None:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _serve_fd(self, fd: int) -> None:
        interpreter = ElmInterpreter(self.bridge, self.voltage_fn)
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([fd], [], [], 0.1)
                if not ready:
                    continue
                data = os.read(fd, 1024)
            except OSError:
                return
            if not data:
                return
            self._answer(interpreter, data, lambda out: os.write(fd, out))

    def _accept_loop(self, server: socket.socket) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([server], [], [], 0.1)
                if not ready:
                    continue
                conn, _ = server.accept()
            except OSError:
                return
            self._sockets.append(conn)
            self._spawn(self._serve_socket, conn, name="elm327-tcp-session")

    def _serve_socket(self, conn: socket.socket) -> None:
        interpreter = ElmInterpreter(self.bridge, self.voltage_fn)
        with conn:
            while not self._stop.is_set():
                try:
                    ready, _, _ = select.select([conn], [], [], 0.1)
                    if not ready:
                        continue
                    data = conn.recv(1024)
                except OSError:
                    return
                if not data:
                    return
                self._answer(interpreter, data, conn.sendall)

    @staticmethod
    def _answer(interpreter: ElmInterpreter, data: bytes, write: Callable[[bytes], object]) -> None:
        try:
            out = interpreter.feed(data)
        except DiagError as exc:
            LOG.warning("ELM327: %s", exc)
            out = b"CAN ERROR\r\r>"
        if out:
            with contextlib.suppress(OSError):
                write(out)

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(1.0)
        self._threads.clear()
        for sock in self._sockets:
            with contextlib.suppress(OSError):
                sock.close()
        self._sockets.clear()
        for fd in self._fds:
            with contextlib.suppress(OSError):
                os.close(fd)
        self._fds.clear()
        if self._started:
            self.bridge.stop()
            self._started = False
        self._stop.clear()

    def __enter__(self) -> Elm327Emulator:
        self._ensure_started()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.stop()
