"""SPHERES API: a simulated SPHERES satellite behind a framed binary link.

Message on the wire: start byte ``0x7E``, payload length (1 byte), source (1 byte: 1 = the
satellite, 2 = the Goggles), message id (1 byte), payload, checksum (1 byte: the low byte of the
sum of length, source, id and payload bytes). Messages (little-endian payloads):

====  ==============  ===========================================================
id    name            payload
====  ==============  ===========================================================
1     STATE           t (f64), position (3 f32), velocity (3 f32), quaternion
                      w x y z (4 f32), body rate (3 f32): the satellite's
                      estimate of its own state (inertial frame)
2     GYRO            t (f64), body rate (3 f32)
3     TEST_START      test number (u8)
4     TEST_TERMINATE  reason (u8: 0 time up, 1 commanded, 2 error)
5     CTRL            mode (u8: 0 position target (inertial), 1 force/torque
                      body, 2 force/torque inertial), 6 f32 (target x y z and
                      yaw-free zeros, or force x y z and torque x y z)
6     TERMINATE_CMD   (empty) the Goggles end the test
====  ==============  ===========================================================

The parser resynchronises on the start byte: a wrong checksum, an unknown id, a payload of the
wrong length, or a length longer than any message (a stray start byte) is counted and skipped,
and the link keeps working.

The simulated satellite (:class:`SpheresSim`) integrates a rigid body (6 DOF) at 100 Hz in
its own thread: thruster force and torque are saturated at ``max_force`` and ``max_torque``; in
position mode it runs its own PD loop to the target, as the SPHERES flight software does.
It sends STATE at ``state_hz`` and GYRO at ``gyro_hz`` with Gaussian noise, TEST_START after
``start_delay`` seconds and TEST_TERMINATE after ``duration``.
"""

from __future__ import annotations

import math
import os
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np

START = 0x7E
SRC_SPHERES, SRC_GOGGLES = 1, 2
STATE, GYRO, TEST_START, TEST_TERMINATE, CTRL, TERMINATE_CMD = 1, 2, 3, 4, 5, 6
PAYLOAD = {STATE: struct.Struct("<d3f3f4f3f"), GYRO: struct.Struct("<d3f"), TEST_START: struct.Struct("<B"),
           TEST_TERMINATE: struct.Struct("<B"), CTRL: struct.Struct("<B6f"), TERMINATE_CMD: struct.Struct("<")}
MAX_PAYLOAD = max(p.size for p in PAYLOAD.values())
MODES = {"position": 0, "force_body": 1, "force_inertial": 2}
MODE_NAMES = {v: k for k, v in MODES.items()}


def pack(msg_id: int, source: int, *values) -> bytes:
    payload = PAYLOAD[msg_id].pack(*values)
    body = bytes([len(payload), source, msg_id]) + payload
    return bytes([START]) + body + bytes([sum(body) & 0xFF])


@dataclass
class ParserStats:
    messages: int = 0
    bad_checksum: int = 0
    unknown_id: int = 0
    bad_length: int = 0
    skipped_bytes: int = 0


class Parser:
    """Streaming parser: ``feed(bytes)`` returns the complete, valid messages (id, source, values)."""

    def __init__(self):
        self.buf = bytearray()
        self.stats = ParserStats()

    def feed(self, data: bytes) -> list[tuple[int, int, tuple]]:
        self.buf += data
        out, b = [], self.buf
        i = 0
        while True:
            j = b.find(START, i)
            if j < 0:
                self.stats.skipped_bytes += len(b) - i
                i = len(b)
                break
            self.stats.skipped_bytes += j - i
            i = j
            if len(b) - i < 5:
                break  # wait for the rest
            n = b[i + 1]
            if n > MAX_PAYLOAD:  # no message is this long: a stray start byte, resync at once
                self.stats.bad_length += 1
                i += 1
                continue
            end = i + 5 + n
            if len(b) < end:
                break
            body = bytes(b[i + 1 : end - 1])
            if (sum(body) & 0xFF) != b[end - 1]:
                self.stats.bad_checksum += 1
                i += 1  # resync on the next start byte
                continue
            src, mid, payload = body[1], body[2], body[3:]
            if mid not in PAYLOAD:
                self.stats.unknown_id += 1
                i = end
                continue
            if len(payload) != PAYLOAD[mid].size:
                self.stats.bad_length += 1
                i = end
                continue
            out.append((mid, src, PAYLOAD[mid].unpack(payload)))
            self.stats.messages += 1
            i = end
        del b[:i]
        return out


def receive(link, parser: Parser, stop: threading.Event):
    """The valid messages arriving on ``link`` until it closes or ``stop`` is set (the reader
    thread of either end)."""
    while not stop.is_set():
        try:
            data = link.recv(4096)
        except OSError:
            return
        if not data:
            return
        yield from parser.feed(data)


def link_pair(kind: str = "socket"):
    """Two connected byte-stream ends: ``socket`` (a Unix socket pair) or ``pty`` (a
    pseudo-terminal pair, as a serial port looks), as (goggles_end, spheres_end) objects with
    ``send(bytes)``, ``recv(n)`` and ``close()``."""
    if kind == "socket":
        a, b = socket.socketpair()
        return _SockEnd(a), _SockEnd(b)
    if kind == "pty":
        import tty

        m, s = os.openpty()
        tty.setraw(m)
        tty.setraw(s)
        return _FdEnd(m), _FdEnd(s)
    raise ValueError(f"link must be 'socket' or 'pty', got {kind!r}")


class _SockEnd:
    def __init__(self, s):
        self.s = s

    def send(self, data):
        self.s.sendall(data)

    def recv(self, n):
        return self.s.recv(n)

    def close(self):
        try:
            self.s.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.s.close()


class _FdEnd:
    """A pty end. Its descriptor is released only once no thread is inside ``send`` or
    ``recv``: a reader still waiting when another thread closes the end would otherwise wake
    on the hang-up and read from whatever the number was reused for next (a fresh socket),
    stealing its bytes."""

    def __init__(self, fd):
        self.fd = fd
        self.closed = False
        self._lock = threading.Lock()
        self._users = 0
        self._wake_r, self._wake_w = os.pipe()

    def _enter(self):
        with self._lock:
            if self.closed:
                return False
            self._users += 1
            return True

    def _leave(self):
        with self._lock:
            self._users -= 1
            if self.closed and self._users == 0:
                self._release()

    def _release(self):
        for fd in (self.fd, self._wake_r, self._wake_w):
            os.close(fd)

    def send(self, data):
        if not self._enter():
            raise OSError("the link is closed")
        try:
            mv = memoryview(data)
            while mv:
                k = os.write(self.fd, mv)
                mv = mv[k:]
        finally:
            self._leave()

    def recv(self, n):
        import select

        if not self._enter():
            return b""
        try:
            while not self.closed:
                r, _, _ = select.select([self.fd, self._wake_r], [], [], 0.5)
                if self.closed:
                    break
                if self.fd in r:
                    try:
                        return os.read(self.fd, n)
                    except OSError:
                        return b""
            return b""
        finally:
            self._leave()

    def close(self):
        with self._lock:
            if self.closed:
                return
            self.closed = True
            os.write(self._wake_w, b"x")  # wakes a reader waiting in select
            if self._users == 0:
                self._release()


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_to_matrix(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@dataclass
class SimParams:
    mass: float = 4.3  # kg (a SPHERES satellite with tank, approximately)
    inertia: tuple = (0.023, 0.024, 0.021)  # kg m^2, diagonal, approximately
    max_force: float = 0.2  # N per axis
    max_torque: float = 0.02  # N m per axis
    kp: float = 0.4  # position-mode PD gains (N/m, N s/m)
    kd: float = 1.2
    state_hz: float = 5.0
    gyro_hz: float = 50.0
    pos_noise: float = 0.002
    gyro_noise: float = 0.001
    start_delay: float = 0.2
    duration: float = 30.0
    dt: float = 0.01


class SpheresSim:
    """The simulated satellite, talking over ``link`` (its end of :func:`link_pair`)."""

    def __init__(self, link, params: SimParams = SimParams(), *, p0=(0.0, 0.0, 0.0), v0=(0.0, 0.0, 0.0),
                 seed: int = 0, test_number: int = 1, realtime: bool = True):
        self.link, self.params, self.test_number, self.realtime = link, params, test_number, realtime
        self.p, self.v = np.array(p0, float), np.array(v0, float)
        self.q, self.w = np.array([1.0, 0, 0, 0]), np.zeros(3)
        self.t = 0.0
        self.mode, self.cmd = "force_inertial", np.zeros(6)
        self.rng = np.random.default_rng(seed)
        self.parser = Parser()
        self.lock = threading.Lock()
        self.started = self.terminated = False
        self._stop = threading.Event()
        self.threads = [threading.Thread(target=self._run, daemon=True), threading.Thread(target=self._read, daemon=True)]

    def start(self):
        for th in self.threads:
            th.start()
        return self

    def truth(self):
        with self.lock:
            return self.t, self.p.copy(), self.v.copy(), self.q.copy(), self.w.copy()

    def _read(self):
        for mid, _, vals in receive(self.link, self.parser, self._stop):
            with self.lock:
                if mid == CTRL:
                    mode = MODE_NAMES.get(vals[0])
                    if mode is not None:
                        self.mode, self.cmd = mode, np.array(vals[1:], float)
                elif mid == TERMINATE_CMD and self.started and not self.terminated:
                    self._terminate(1)

    def _send(self, data):
        try:
            self.link.send(data)
        except OSError:
            self._stop.set()

    def _terminate(self, reason):
        self.terminated = True
        self._send(pack(TEST_TERMINATE, SRC_SPHERES, reason))

    def _step(self):
        pr, dt = self.params, self.params.dt
        R = quat_to_matrix(self.q)
        if self.mode == "position":
            f = pr.kp * (self.cmd[:3] - self.p) - pr.kd * self.v
            tau = np.zeros(3)
        elif self.mode == "force_body":
            f, tau = R @ self.cmd[:3], self.cmd[3:]
        else:
            f, tau = self.cmd[:3], self.cmd[3:]
        f = np.clip(f, -pr.max_force, pr.max_force)
        tau = np.clip(tau, -pr.max_torque, pr.max_torque)
        J = np.array(pr.inertia)
        self.v = self.v + f / pr.mass * dt
        self.p = self.p + self.v * dt
        self.w = self.w + (tau - np.cross(self.w, J * self.w)) / J * dt
        th = np.linalg.norm(self.w) * dt
        if th > 0:
            ax = self.w / np.linalg.norm(self.w)
            self.q = _qmul(self.q, np.r_[math.cos(th / 2), math.sin(th / 2) * ax])
            self.q /= np.linalg.norm(self.q)
        self.t += dt

    def _run(self):
        pr = self.params
        k, t0 = 0, time.monotonic()
        n_state, n_gyro = max(1, round(1 / (pr.state_hz * pr.dt))), max(1, round(1 / (pr.gyro_hz * pr.dt)))
        while not self._stop.is_set():
            with self.lock:
                self._step()
                k += 1
                t = self.t
                if not self.started and t >= pr.start_delay:
                    self.started = True
                    self._send(pack(TEST_START, SRC_SPHERES, self.test_number))
                if self.started and not self.terminated and t >= pr.start_delay + pr.duration:
                    self._terminate(0)
                if k % n_gyro == 0:
                    g = self.w + self.rng.normal(0, pr.gyro_noise, 3)
                    self._send(pack(GYRO, SRC_SPHERES, t, *g))
                if k % n_state == 0:
                    p = self.p + self.rng.normal(0, pr.pos_noise, 3)
                    self._send(pack(STATE, SRC_SPHERES, t, *p, *self.v, *self.q, *self.w))
            if self.realtime:
                delay = t0 + k * pr.dt - time.monotonic()
                if delay > 0:
                    time.sleep(delay)

    def close(self):
        self._stop.set()
        self.link.close()


@dataclass
class Stamped:
    t: float
    values: tuple
    received: float = field(default_factory=time.monotonic)


class Spheres:
    """The Goggles' end of the link (``init_spheres``): a background thread receives messages
    and keeps the latest time-stamped state and gyro."""

    def __init__(self, link):
        self.link = link
        self.parser = Parser()
        self.state: Stamped | None = None
        self.gyro: Stamped | None = None
        self._start, self._term = threading.Event(), threading.Event()
        self.test_number = None
        self.terminate_reason = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    @property
    def stats(self) -> ParserStats:
        return self.parser.stats

    def _read(self):
        for mid, _, vals in receive(self.link, self.parser, self._stop):
            with self._lock:
                if mid == STATE:
                    self.state = Stamped(vals[0], vals[1:])
                elif mid == GYRO:
                    self.gyro = Stamped(vals[0], vals[1:])
                elif mid == TEST_START:
                    self.test_number = vals[0]
                    self._start.set()
                elif mid == TEST_TERMINATE:
                    self.terminate_reason = vals[0]
                    self._term.set()
        self._term.set()  # a closed link ends the test

    def wait_test_start(self, timeout: float | None = None) -> bool:
        return self._start.wait(timeout)

    def test_terminated(self) -> bool:
        return self._term.is_set()

    def latest_state(self):
        """(t, position (3,), velocity (3,), quaternion (4,), rate (3,)) or None."""
        with self._lock:
            s = self.state
        if s is None:
            return None
        v = np.array(s.values)
        return s.t, v[0:3], v[3:6], v[6:10], v[10:13]

    def latest_gyro(self):
        with self._lock:
            g = self.gyro
        return None if g is None else (g.t, np.array(g.values))

    def send_ctrl(self, mode: str, values) -> None:
        """``mode`` ``position`` (an inertial target x y z), ``force_body`` or ``force_inertial``
        (force x y z, N, and torque x y z, N m)."""
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        v = np.asarray(values, float).ravel()
        if v.size not in (3, 6) or not np.isfinite(v).all():
            raise ValueError(f"control values must be 3 or 6 finite numbers, got {values!r}")
        v = np.r_[v, np.zeros(6 - v.size)]
        self.link.send(pack(CTRL, SRC_GOGGLES, MODES[mode], *v))

    def terminate_test(self) -> None:
        self.link.send(pack(TERMINATE_CMD, SRC_GOGGLES))

    def close(self):
        self._stop.set()
        self.link.close()


def init_spheres(kind: str = "sim", *, link: str = "socket", params: SimParams = SimParams(), **sim_kw):
    """(Spheres handle, simulator or None). ``kind`` ``sim`` starts a simulated satellite on the
    other end of a fresh link."""
    if kind != "sim":
        raise ValueError(f"only the simulated satellite is available here (kind='sim'), got {kind!r}")
    mine, theirs = link_pair(link)
    sim = SpheresSim(theirs, params, **sim_kw).start()
    return Spheres(mine), sim
