"""The follower on a UDP socket, for a flight simulator: one datagram a command, answered with
the setpoint of the cycle that took it.

Formats (little-endian, fixed size; `struct` strings):

    command  "<4sHHId3d", 44 bytes: b"HTCC", version 1, flags (bit 0: stop), sequence number,
             the sender's time (s), Gx, Gy, Gz demanded at the head (g)
    setpoint "<4sHHId9d3d", 116 bytes: b"HTCS", version 1, status (0 tracking, 1 fall-back,
             2 stopping, 3 at rest), the sequence number of the command answered, the follower's
             time (s), ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ (rad, rad/s, rad/s²), Gx, Gy, Gz (g)

The session starts with the first valid command and runs its cycles on the wall clock at the
follower's rate; each cycle takes the newest command that arrived since the last (the others
are superseded, and counted) and answers its sender. A datagram of another size, magic or
version is malformed; one whose G is not finite or beyond MAX_G is out of range: each is counted
and ignored. A command with the stop flag starts the controlled stop; silence for watchdog_s
starts it too. The session ends when the follower is at rest after a stop (or on Ctrl-C, which
is a stop too, and then ends at rest).
"""

from __future__ import annotations

import math
import select
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.errors import ProblemError
from ..model.machine import Machine
from .follower import Follower
from .settings import FollowSettings

COMMAND = struct.Struct("<4sHHId3d")
SETPOINT = struct.Struct("<4sHHId9d3d")
COMMAND_MAGIC, SETPOINT_MAGIC, VERSION = b"HTCC", b"HTCS", 1
STOP_FLAG = 1
MAX_G = 20.0  # |G| components beyond this are out of range (g)
STATUS = {"tracking": 0, "fallback": 1, "stopping": 2, "at rest": 3}
FIRST_COMMAND_S = 600.0  # how long a session waits for its first command


@dataclass(frozen=True)
class Command:
    seq: int
    t: float
    g: tuple[float, float, float]
    stop: bool


def parse(data: bytes) -> Command | str:
    """A command, or why not: "malformed" or "out of range"."""
    if len(data) != COMMAND.size:
        return "malformed"
    magic, version, flags, seq, t, gx, gy, gz = COMMAND.unpack(data)
    if magic != COMMAND_MAGIC or version != VERSION:
        return "malformed"
    if not all(math.isfinite(v) for v in (t, gx, gy, gz)) or max(abs(gx), abs(gy), abs(gz)) > MAX_G:
        return "out of range"
    return Command(seq, t, (gx, gy, gz), bool(flags & STOP_FLAG))


def pack_command(seq: int, t: float, g: tuple[float, float, float], stop: bool = False) -> bytes:
    return COMMAND.pack(COMMAND_MAGIC, VERSION, STOP_FLAG if stop else 0, seq, t, *g)


def unpack_setpoint(data: bytes) -> tuple[int, int, float, tuple[float, ...], tuple[float, ...]]:
    """(status, sequence number, time, joints, G) of a setpoint datagram."""
    magic, version, status, seq, t, *rest = SETPOINT.unpack(data)
    if magic != SETPOINT_MAGIC or version != VERSION:
        raise ValueError("not a setpoint datagram")
    return status, seq, t, tuple(rest[:9]), tuple(rest[9:])


def address(text: str) -> tuple[str, int]:
    """HOST:PORT, or ProblemError naming --udp."""
    host, _, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not host or not 0 <= number <= 65535:
        raise ProblemError("command line", "--udp", text, "must be HOST:PORT with a port from 0 to 65535")
    return host, number


@dataclass
class Session:
    """What a UDP session came to: the follower and the commands it took (time s, G), counts."""

    follower: Follower
    commands: list[tuple[float, tuple[float, float, float]]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=lambda: {"received": 0, "taken": 0, "superseded": 0,
                                                             "malformed": 0, "out of range": 0, "answered": 0})


def serve(machine: Machine, settings: FollowSettings, host: str, port: int,
          on_listen=None) -> Session:  # noqa: ANN001 - on_listen(host, port), told once bound
    """Run one session on (host, port) (port 0: any free one) until the follower rests after a stop."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise ProblemError("command line", "--udp", f"{host}:{port}", f"cannot listen there ({exc.strerror})") \
                from None
        sock.setblocking(False)
        if on_listen is not None:
            on_listen(*sock.getsockname()[:2])
        f = Follower(machine, settings)
        session = Session(f)
        first, sender = _first_command(sock, session)
        if first is None:
            return session
        wall0, t0 = time.perf_counter(), f.t
        pending: tuple[Command, tuple] | None = (first, sender)
        while f.counts.rest_at is None:
            try:
                if pending is None:  # the cycle's time, then every datagram that came by then
                    time.sleep(max(0.0, wall0 + (f.t - t0) - time.perf_counter()))
                    pending = _drain(sock, session)
            except KeyboardInterrupt:
                f.stop("interrupted")
            command, reply_to = pending if pending is not None else (None, None)
            pending = None
            if command is not None:
                session.counts["taken"] += 1
                session.commands.append((f.t, command.g))
                if command.stop:
                    f.stop("stop commanded")
            sp = f.step(f.t, command.g if command is not None else None)
            if reply_to is not None:
                sock.sendto(SETPOINT.pack(SETPOINT_MAGIC, VERSION, STATUS[sp.status], command.seq, sp.t, *sp.joints,
                                          *sp.g), reply_to)
                session.counts["answered"] += 1
        return session


def _first_command(sock: socket.socket, session: Session) -> tuple[Command | None, tuple | None]:
    """The first valid command (and its sender), waiting up to FIRST_COMMAND_S."""
    end = time.perf_counter() + FIRST_COMMAND_S
    while time.perf_counter() < end:
        select.select([sock], [], [], max(0.0, end - time.perf_counter()))
        newest = _drain(sock, session)
        if newest is not None:
            return newest
    return None, None


def _drain(sock: socket.socket, session: Session) -> tuple[Command, tuple] | None:
    """Every datagram waiting: the newest valid command and its sender (the others counted)."""
    newest = None
    while True:
        try:
            data, sender = sock.recvfrom(2048)
        except (BlockingIOError, InterruptedError):
            return newest
        session.counts["received"] += 1
        parsed = parse(data)
        if isinstance(parsed, str):
            session.counts[parsed] += 1
            continue
        if newest is not None:
            session.counts["superseded"] += 1
        newest = (parsed, sender)


def demand_of(session: Session) -> tuple[np.ndarray, np.ndarray]:
    """The commands the session took as a demand: times (s) and G (g), held between them."""
    t = np.array([c[0] for c in session.commands])
    g = np.array([c[1] for c in session.commands])
    return t, g
