"""Two ODrive axes per robot behind an SLCAN adapter, as `formation-robot`'s `odrive_can`
driver sees them (docs/deployment.md, section 2; docs/simulator.md, "SIL").

The robot writes Lawicel SLCAN records (``C``, ``S6``, ``O``, ``t<id><len><data>``, each
ended by ``\\r``) to its end of a pseudo-terminal; :class:`OdriveEmulator` reads them from
the other end and answers as the firmware does over CANSimple (11-bit id = node << 5 |
command):

- ``Set_Axis_State`` (0x07): 8 asks for closed loop, which an axis with an error refuses;
  1 is idle. ``Set_Controller_Mode`` (0x0B) is recorded. ``Clear_Errors`` (0x18) clears
  the axis error; ``Estop`` (0x02) sets one and goes idle.
- ``Set_Input_Vel`` (0x0D, float32 turns/s, float32 torque feed-forward): the axis's
  velocity set-point, used only in closed loop.
- The watchdog: once enabled (an ``RxSdo`` write of the enable endpoint, or
  ``watchdog_timeout`` given here, as odrivetool would have set it), an axis in closed
  loop that gets no ``Set_Input_Vel`` for the timeout reports WATCHDOG_TIMER_EXPIRED and
  goes idle: the motor stops.
- ``RxSdo`` (0x04, firmware 0.6) writes and reads of the watchdog endpoints; a read is
  answered with ``TxSdo`` (0x05). Other endpoints are ignored, as an unknown one is.
- Every ``heartbeat_period`` of the world's time: ``Heartbeat`` (0x01: axis error u32,
  axis state u8, procedure result u8, trajectory done u8) and ``Get_Encoder_Estimates``
  (0x09: position [turns], velocity [turns/s], float32) of each axis.

Time is the world's (the simulated clock): :meth:`OdriveEmulator.advance` is called with
it. :meth:`silence` makes the board stop answering (a dead board or cable): nothing goes
out, nothing coming in is obeyed, and the motors are no longer driven.
"""

from __future__ import annotations

import errno
import os
import struct
from dataclasses import dataclass, field

# CANSimple command ids (FIELD_NOTES, and the DBC files of the PyPI package odrive-can).
HEARTBEAT = 0x01
ESTOP = 0x02
RX_SDO = 0x04
TX_SDO = 0x05
SET_AXIS_STATE = 0x07
GET_ENCODER_ESTIMATES = 0x09
SET_CONTROLLER_MODE = 0x0B
SET_INPUT_VEL = 0x0D
CLEAR_ERRORS = 0x18

AXIS_STATE_IDLE = 1
AXIS_STATE_CLOSED_LOOP = 8
#: ODrive 0.5 AxisError.WATCHDOG_TIMER_EXPIRED (0.6 reports it as a disarm reason with the
#: same effect: the axis goes idle); ESTOP_REQUESTED.
AXIS_ERROR_WATCHDOG = 0x800
AXIS_ERROR_ESTOP = 0x4000

#: The endpoint ids of the watchdog the emulated firmware answers to (drive.options of the
#: robot's config name them, as flat_endpoints.json of a real firmware does).
WATCHDOG_TIMEOUT_ENDPOINT = 271
ENABLE_WATCHDOG_ENDPOINT = 272


def frame_id(node: int, cmd: int) -> int:
    return (node << 5) | cmd


def slcan_encode(can_id: int, data: bytes) -> bytes:
    """One standard data frame as an SLCAN record: t<id, 3 hex><len><data hex>\\r."""
    if not 0 <= can_id <= 0x7FF or len(data) > 8:
        raise ValueError(f"slcan_encode: id 0x{can_id:X} / {len(data)} bytes is not a standard frame")
    return b"t%03X%d%s\r" % (can_id, len(data), data.hex().upper().encode())


def slcan_decode(record: bytes):
    """(id, data) of a ``t`` record without its terminator; None for anything else
    (commands such as ``O``, remote or extended frames, garbage)."""
    if len(record) < 5 or record[:1] != b"t":
        return None
    try:
        can_id = int(record[1:4], 16)
        n = int(record[4:5], 16)
    except ValueError:
        return None
    if can_id > 0x7FF or n > 8 or len(record) < 5 + 2 * n:
        return None
    try:
        return can_id, bytes.fromhex(record[5:5 + 2 * n].decode("ascii"))
    except ValueError:
        return None


@dataclass
class Axis:
    """One ODrive axis: its state machine, set-point, watchdog and encoder."""

    node: int
    state: int = AXIS_STATE_IDLE
    error: int = 0
    setpoint: float = 0.0           #: [turns/s] Set_Input_Vel
    control_mode: int = 0
    input_mode: int = 0
    watchdog_timeout: float = 0.0   #: [s] 0: not set
    watchdog_enabled: bool = False
    last_setpoint: float = -1.0     #: [s] world time of the last Set_Input_Vel
    pos: float = 0.0                #: [turns] encoder position estimate
    vel: float = 0.0                #: [turns/s] encoder velocity estimate
    setpoints: int = 0              #: Set_Input_Vel frames received

    def driven(self) -> float:
        """[turns/s] what the motor is asked to turn at: the set-point in closed loop."""
        return self.setpoint if self.state == AXIS_STATE_CLOSED_LOOP and not self.error else 0.0


@dataclass
class EmulatorStats:
    frames_in: int = 0
    frames_out: int = 0
    ignored: int = 0            #: records that are not frames for these nodes
    watchdog_trips: int = 0
    opened: int = 0             #: SLCAN ``O`` (channel opened)
    log: list = field(default_factory=list)   #: (t, text) of notable events


class OdriveEmulator:
    """The two axes (`nodes` = left, right node ids) on one SLCAN link.

    `fd` is the pty master the robot's adapter port is the slave of (raw mode,
    non-blocking), or None for a unit test that feeds :meth:`feed` and reads :meth:`take_output`.
    """

    def __init__(self, nodes=(0, 1), fd: int | None = None, heartbeat_period: float = 0.1,
                 watchdog_timeout: float = 0.0):
        if len(nodes) != 2 or len(set(nodes)) != 2 or not all(0 <= n <= 63 for n in nodes):
            raise ValueError(f"OdriveEmulator: nodes must be two distinct node ids 0-63, got {nodes!r}")
        self.axes = [Axis(int(n)) for n in nodes]
        for a in self.axes:
            a.watchdog_timeout = float(watchdog_timeout)
            a.watchdog_enabled = watchdog_timeout > 0
        self.fd = fd
        self.heartbeat_period = float(heartbeat_period)
        self.silent = False
        self.stats = EmulatorStats()
        self._rx = bytearray()
        self._tx = bytearray()
        self._next_heartbeat = 0.0
        self._now = 0.0

    # -- the link ---------------------------------------------------------------------
    def poll(self, now: float) -> None:
        """Reads what the robot wrote (non-blocking) and handles every complete record."""
        self._now = now
        if self.fd is not None:
            while True:
                try:
                    chunk = os.read(self.fd, 65536)
                except BlockingIOError:
                    break
                except OSError as exc:  # EIO: the robot's end is closed (between reconnects)
                    if exc.errno in (errno.EIO, errno.EAGAIN):
                        break
                    raise
                if not chunk:
                    break
                self._rx += chunk
        self._handle_records()

    def feed(self, data: bytes, now: float) -> None:
        """Bytes from the robot, for a test without a pty."""
        self._now = now
        self._rx += data
        self._handle_records()

    def take_output(self) -> bytes:
        out, self._tx = bytes(self._tx), bytearray()
        return out

    def flush(self) -> None:
        """Writes what is queued for the robot (a full pty drops the rest: the robot was not
        reading, as a real adapter's buffer overflows)."""
        if self.fd is None or not self._tx:
            return
        try:
            n = os.write(self.fd, self._tx)
            del self._tx[:n]
        except (BlockingIOError, OSError):
            self._tx.clear()

    def silence(self) -> None:
        """The board stops answering: no frames out, nothing obeyed, motors not driven."""
        self.silent = True
        self.stats.log.append((self._now, "silenced"))

    # -- time -------------------------------------------------------------------------
    def advance(self, now: float, wheel_turns=None) -> None:
        """World time `now` [s]: the watchdog, then heartbeats and encoder estimates when
        due. `wheel_turns` (left, right) = (position [turns], velocity [turns/s]) of each
        motor from the world, for the encoder estimates."""
        self._now = now
        if wheel_turns is not None:
            for a, (p, v) in zip(self.axes, wheel_turns):
                a.pos, a.vel = float(p), float(v)
        if self.silent:
            return
        for a in self.axes:
            if (a.state == AXIS_STATE_CLOSED_LOOP and a.watchdog_enabled and a.watchdog_timeout > 0
                    and now - a.last_setpoint > a.watchdog_timeout):
                a.error |= AXIS_ERROR_WATCHDOG
                a.state = AXIS_STATE_IDLE
                self.stats.watchdog_trips += 1
                self.stats.log.append((now, f"node {a.node}: watchdog expired, axis idle"))
        if now + 1e-9 >= self._next_heartbeat:
            self._next_heartbeat = now + self.heartbeat_period
            for a in self.axes:
                self._send(frame_id(a.node, HEARTBEAT), struct.pack("<IBBBB", a.error, a.state, 0, 0, 0))
                self._send(frame_id(a.node, GET_ENCODER_ESTIMATES), struct.pack("<ff", a.pos, a.vel))

    def driven(self) -> tuple[float, float]:
        """[turns/s] what the two motors are driven at now (0 when idle, faulted or silent)."""
        if self.silent:
            return 0.0, 0.0
        return self.axes[0].driven(), self.axes[1].driven()

    # -- internals --------------------------------------------------------------------
    def _send(self, can_id: int, data: bytes) -> None:
        self._tx += slcan_encode(can_id, data)
        self.stats.frames_out += 1

    def _handle_records(self) -> None:
        while True:
            cut = [i for i in (self._rx.find(b"\r"), self._rx.find(b"\n")) if i >= 0]
            if not cut:
                if len(self._rx) > 4096:   # no terminator in 4 kB: not SLCAN, drop it
                    self._rx.clear()
                return
            i = min(cut)
            rec, self._rx = bytes(self._rx[:i]), self._rx[i + 1:]
            if not rec:
                continue
            self._record(rec)

    def _record(self, rec: bytes) -> None:
        if self.silent:
            return
        c = rec[:1]
        if c in (b"C", b"S", b"O"):     # close, bitrate, open: the adapter acknowledges
            if c == b"O":
                self.stats.opened += 1
            self._tx += b"\r"
            return
        fr = slcan_decode(rec)
        if fr is None:
            self.stats.ignored += 1
            return
        can_id, data = fr
        node, cmd = can_id >> 5, can_id & 0x1F
        axis = next((a for a in self.axes if a.node == node), None)
        if axis is None:
            self.stats.ignored += 1
            return
        self.stats.frames_in += 1
        self._command(axis, cmd, data)

    def _command(self, a: Axis, cmd: int, data: bytes) -> None:
        now = self._now
        if cmd == SET_INPUT_VEL and len(data) >= 4:
            a.setpoint = struct.unpack_from("<f", data)[0]
            a.last_setpoint = now
            a.setpoints += 1
        elif cmd == SET_AXIS_STATE and len(data) >= 4:
            want = struct.unpack_from("<I", data)[0]
            if want == AXIS_STATE_CLOSED_LOOP and not a.error:
                a.state = AXIS_STATE_CLOSED_LOOP
                a.last_setpoint = now   # the watchdog counts from the arming
            elif want == AXIS_STATE_IDLE:
                a.state = AXIS_STATE_IDLE
        elif cmd == SET_CONTROLLER_MODE and len(data) >= 8:
            a.control_mode, a.input_mode = struct.unpack_from("<II", data)
        elif cmd == CLEAR_ERRORS:
            a.error = 0
        elif cmd == ESTOP:
            a.error |= AXIS_ERROR_ESTOP
            a.state = AXIS_STATE_IDLE
        elif cmd == RX_SDO and len(data) >= 8:
            self._sdo(a, data)

    def _sdo(self, a: Axis, data: bytes) -> None:
        opcode, endpoint = data[0], data[1] | data[2] << 8
        value = data[4:8]
        if endpoint == WATCHDOG_TIMEOUT_ENDPOINT:
            if opcode == 1:
                a.watchdog_timeout = struct.unpack("<f", value)[0]
            raw = struct.pack("<f", a.watchdog_timeout)
        elif endpoint == ENABLE_WATCHDOG_ENDPOINT:
            if opcode == 1:
                a.watchdog_enabled = value[0] != 0
            raw = struct.pack("<I", 1 if a.watchdog_enabled else 0)
        else:
            return
        if opcode == 0:
            self._send(frame_id(a.node, TX_SDO), bytes([0, data[1], data[2], 0]) + raw)
