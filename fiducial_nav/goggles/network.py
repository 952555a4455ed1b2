"""Network API: image frames over TCP between the Goggles (server) and a ground station.

Wire format of one frame: a 4-byte big-endian length ``L`` of what follows, then a 24-byte
header ``>2sBBdHHBBIH`` (magic ``b"GF"``, version 1, camera id, timestamp in seconds (float64),
width, height, pixel format (0 = 8-bit grey), compression (0 none, 1 zlib whole frame,
2 zlib in chunks), chunk size (bytes of raw image per chunk; 0 unless chunked), reserved),
then the payload: raw pixels, one zlib stream, or for chunks a sequence of ``>I`` length +
zlib stream, one per ``chunk`` raw bytes (the thesis' 10 kB chunks, sized to the Goggles'
128 kB cache).

A receiver checks ``L`` against its maximum frame size before allocating, and every field and
length against the header; a malformed frame raises :class:`FrameError`. The server closes a
connection that sent a malformed frame (the reason logged and counted) and keeps serving the
others. Frames to send go into a bounded queue per client; when a client is slower than the
camera the oldest frame is dropped (counted), so ``send_image`` never blocks the navigation loop.
"""

from __future__ import annotations

import logging
import socket
import struct
import threading
import time
import zlib
from collections import deque
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger("goggles.network")

MAGIC, VERSION = b"GF", 1
HEADER = struct.Struct(">2sBBdHHBBIH")
COMPRESSION = {"none": 0, "zlib": 1, "zlib-chunked": 2}
DEFAULT_CHUNK = 10 * 1024
DEFAULT_MAX_FRAME = 64 * 1024 * 1024


class FrameError(ValueError):
    """A malformed or oversized frame."""


@dataclass
class Frame:
    camera_id: int
    timestamp: float
    image: np.ndarray
    compression: str = "none"
    wire_bytes: int = 0


def downscale_image(img: np.ndarray) -> np.ndarray:
    """Half the width and height (each output pixel the mean of a 2x2 block, rounded)."""
    a = _check_image(img)
    h, w = a.shape[0] // 2 * 2, a.shape[1] // 2 * 2
    if h == 0 or w == 0:
        raise ValueError(f"image {a.shape} too small to halve")
    b = a[:h, :w].astype(np.uint16)
    s = b[0::2, 0::2] + b[1::2, 0::2] + b[0::2, 1::2] + b[1::2, 1::2]
    return ((s + 2) // 4).astype(np.uint8)


def _check_image(img) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype != np.uint8 or a.ndim != 2:
        raise ValueError(f"frames carry 8-bit grey images (H, W) uint8, got {a.dtype} {a.shape}")
    if a.size == 0 or a.shape[0] > 65535 or a.shape[1] > 65535:
        raise ValueError(f"image shape {a.shape} outside 1..65535 per side")
    return np.ascontiguousarray(a)


def encode_frame(img, camera_id: int = 0, timestamp: float = 0.0, compression: str = "none",
                 chunk: int = DEFAULT_CHUNK, level: int = 6) -> bytes:
    """One frame on the wire (length prefix included)."""
    a = _check_image(img)
    if compression not in COMPRESSION:
        raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, got {compression!r}")
    if not (isinstance(camera_id, int) and 0 <= camera_id <= 255):
        raise ValueError(f"camera_id must be 0..255, got {camera_id!r}")
    if not np.isfinite(timestamp):
        raise ValueError("timestamp must be finite")
    raw = a.tobytes()
    if compression == "none":
        payload, csize = raw, 0
    elif compression == "zlib":
        payload, csize = zlib.compress(raw, level), 0
    else:
        if not (isinstance(chunk, int) and 1 <= chunk <= 2**31):
            raise ValueError(f"chunk must be a positive number of bytes, got {chunk!r}")
        parts = []
        for i in range(0, len(raw), chunk):
            z = zlib.compress(raw[i : i + chunk], level)
            parts += [struct.pack(">I", len(z)), z]
        payload, csize = b"".join(parts), chunk
    head = HEADER.pack(MAGIC, VERSION, camera_id, float(timestamp), a.shape[1], a.shape[0], 0,
                       COMPRESSION[compression], csize, 0)
    return struct.pack(">I", len(head) + len(payload)) + head + payload


def _inflate(z: bytes, limit: int) -> bytes:
    d = zlib.decompressobj()
    try:
        out = d.decompress(z, limit + 1)
    except zlib.error as e:
        raise FrameError(f"bad zlib data: {e}") from None
    if len(out) > limit or d.unconsumed_tail or not d.eof:
        raise FrameError("compressed data does not decode to the declared size")
    return out


def decode_frame(body: bytes) -> Frame:
    """A frame from the bytes after the length prefix."""
    if len(body) < HEADER.size:
        raise FrameError(f"frame of {len(body)} bytes is shorter than its {HEADER.size}-byte header")
    magic, ver, cam, ts, w, h, fmt, comp, csize, _ = HEADER.unpack_from(body)
    if magic != MAGIC or ver != VERSION:
        raise FrameError(f"bad magic/version {magic!r}/{ver}")
    if fmt != 0:
        raise FrameError(f"unknown pixel format {fmt}")
    if w == 0 or h == 0:
        raise FrameError(f"empty image {w}x{h}")
    names = {v: k for k, v in COMPRESSION.items()}
    if comp not in names:
        raise FrameError(f"unknown compression {comp}")
    n = w * h
    p = memoryview(body)[HEADER.size :]
    if comp == 0:
        if len(p) != n:
            raise FrameError(f"payload of {len(p)} bytes for a {w}x{h} image")
        raw = bytes(p)
    elif comp == 1:
        raw = _inflate(bytes(p), n)
    else:
        if csize == 0:
            raise FrameError("chunked frame with chunk size 0")
        parts, off, got = [], 0, 0
        while off < len(p):
            if off + 4 > len(p):
                raise FrameError("truncated chunk length")
            (m,) = struct.unpack_from(">I", p, off)
            off += 4
            if off + m > len(p):
                raise FrameError("truncated chunk")
            part = _inflate(bytes(p[off : off + m]), min(csize, n - got))
            parts.append(part)
            got += len(part)
            off += m
        raw = b"".join(parts)
    if len(raw) != n:
        raise FrameError(f"image data of {len(raw)} bytes for a {w}x{h} image")
    img = np.frombuffer(raw, np.uint8).reshape(h, w)
    return Frame(cam, ts, img, names[comp], 4 + len(body))


def _recv_exact(sock: socket.socket, n: int) -> bytes | None:
    """n bytes, or None if the peer closed before the first byte; FrameError if mid-way."""
    buf = bytearray(n)
    view, got = memoryview(buf), 0
    while got < n:
        k = sock.recv_into(view[got:], n - got)
        if k == 0:
            if got == 0:
                return None
            raise FrameError(f"connection closed mid-frame ({got} of {n} bytes)")
        got += k
    return bytes(buf)


def read_frame(sock: socket.socket, max_frame_bytes: int = DEFAULT_MAX_FRAME) -> Frame | None:
    """The next frame from ``sock``; None at a clean end of stream."""
    head = _recv_exact(sock, 4)
    if head is None:
        return None
    (n,) = struct.unpack(">I", head)
    if n > max_frame_bytes:
        raise FrameError(f"frame of {n} bytes exceeds the {max_frame_bytes}-byte maximum")
    if n < HEADER.size:
        raise FrameError(f"frame of {n} bytes is shorter than its header")
    body = _recv_exact(sock, n)
    if body is None:
        raise FrameError("connection closed after a length header")
    return decode_frame(body)


@dataclass
class ServerStats:
    clients_accepted: int = 0
    frames_queued: int = 0
    frames_sent: int = 0
    frames_dropped: int = 0  # oldest dropped from a full client queue
    bytes_sent: int = 0
    frames_received: int = 0
    malformed: int = 0  # connections closed for a malformed incoming frame
    reasons: list = field(default_factory=list)


class _Client:
    def __init__(self, server, conn, addr):
        self.server, self.conn, self.addr = server, conn, addr
        self.queue: deque = deque()
        self.cv = threading.Condition()
        self.closed = False
        self.sender = threading.Thread(target=self._send_loop, daemon=True)
        self.reader = threading.Thread(target=self._read_loop, daemon=True)

    def push(self, data: bytes) -> None:
        with self.cv:
            if self.closed:
                return
            if len(self.queue) >= self.server.queue_frames:
                self.queue.popleft()
                self.server._count("frames_dropped")
            self.queue.append(data)
            self.cv.notify()

    def _send_loop(self):
        try:
            while True:
                with self.cv:
                    while not self.queue and not self.closed:
                        self.cv.wait()
                    if self.closed:
                        return
                    data = self.queue.popleft()
                self.conn.sendall(data)
                self.server._count("frames_sent", bytes_sent=len(data))
        except OSError:
            self.close()

    def _read_loop(self):
        try:
            while not self.closed:
                f = read_frame(self.conn, self.server.max_frame_bytes)
                if f is None:
                    break
                self.server._count("frames_received")
                if self.server.on_frame:
                    self.server.on_frame(f)
        except FrameError as e:
            log.warning("closing %s: %s", self.addr, e)
            self.server._count("malformed", reason=f"{self.addr}: {e}")
        except OSError:
            pass
        self.close()

    def close(self):
        with self.cv:
            if self.closed:
                return
            self.closed = True
            self.cv.notify_all()
        try:
            self.conn.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.conn.close()


class GogglesServer:
    """TCP server on the Goggles (127.0.0.1 unless told otherwise). ``send_image`` encodes once
    and queues the frame for every connected ground station; it never blocks."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, max_frame_bytes: int = DEFAULT_MAX_FRAME,
                 queue_frames: int = 4, compression: str = "none", chunk: int = DEFAULT_CHUNK, on_frame=None):
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, got {compression!r}")
        if not (isinstance(queue_frames, int) and queue_frames >= 1):
            raise ValueError(f"queue_frames must be a positive integer, got {queue_frames!r}")
        if not (isinstance(max_frame_bytes, int) and max_frame_bytes > HEADER.size):
            raise ValueError(f"max_frame_bytes must exceed the {HEADER.size}-byte header, got {max_frame_bytes!r}")
        self.max_frame_bytes, self.queue_frames = max_frame_bytes, queue_frames
        self.compression, self.chunk, self.on_frame = compression, chunk, on_frame
        self.stats = ServerStats()
        self._lock = threading.Lock()
        self._clients: list[_Client] = []
        self._sock = socket.create_server((host, port))
        self.address = self._sock.getsockname()[:2]
        self._running = True
        self._acceptor = threading.Thread(target=self._accept_loop, daemon=True)
        self._acceptor.start()

    def _count(self, name, bytes_sent=0, reason=None):
        with self._lock:
            setattr(self.stats, name, getattr(self.stats, name) + 1)
            self.stats.bytes_sent += bytes_sent
            if reason is not None and len(self.stats.reasons) < 100:
                self.stats.reasons.append(reason)

    def _accept_loop(self):
        while self._running:
            try:
                conn, addr = self._sock.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            c = _Client(self, conn, addr)
            with self._lock:
                self._clients = [k for k in self._clients if not k.closed] + [c]
                self.stats.clients_accepted += 1
            c.sender.start()
            c.reader.start()

    @property
    def clients(self) -> int:
        with self._lock:
            return sum(not c.closed for c in self._clients)

    def send_image(self, img, camera_id: int = 0, timestamp: float | None = None) -> int:
        """Queue one frame for every client; returns the frame's wire size."""
        data = encode_frame(img, camera_id, time.time() if timestamp is None else timestamp, self.compression,
                            self.chunk)
        with self._lock:
            clients = [c for c in self._clients if not c.closed]
            self.stats.frames_queued += 1
        for c in clients:
            c.push(data)
        return len(data)

    def close(self):
        self._running = False
        try:
            self._sock.close()
        except OSError:
            pass
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            c.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class GroundClient:
    """The ground station's end: connect, then ``receive()`` frames."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, max_frame_bytes: int = DEFAULT_MAX_FRAME,
                 timeout: float | None = 10.0):
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self.max_frame_bytes = max_frame_bytes
        self.frames = 0
        self.bytes = 0

    def receive(self) -> Frame | None:
        f = read_frame(self.sock, self.max_frame_bytes)
        if f is not None:
            self.frames += 1
            self.bytes += f.wire_bytes
        return f

    def send_image(self, img, camera_id: int = 0, timestamp: float = 0.0, compression: str = "none") -> None:
        self.sock.sendall(encode_frame(img, camera_id, timestamp, compression))

    def close(self):
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
