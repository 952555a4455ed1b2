"""Network API: frame round trips, malformed input on both ends, slow clients, a 10,000-frame soak."""

import socket
import struct
import threading
import time
import tracemalloc

import numpy as np
import pytest

from fiducial_nav.goggles.network import (HEADER, FrameError, GogglesServer, GroundClient, decode_frame, downscale_image,
                                          encode_frame)


def _img(rng, h=48, w=64):
    return rng.integers(0, 256, (h, w)).astype(np.uint8)


@pytest.mark.parametrize("comp", ["none", "zlib", "zlib-chunked"])
def test_round_trip(rng, comp):
    img = _img(rng, 123, 77)
    b = encode_frame(img, 3, 12.25, comp, chunk=1000)
    (n,) = struct.unpack(">I", b[:4])
    assert n == len(b) - 4
    f = decode_frame(b[4:])
    assert np.array_equal(f.image, img) and f.camera_id == 3 and f.timestamp == 12.25 and f.compression == comp


def test_downscale():
    a = np.arange(16, dtype=np.uint8).reshape(4, 4)
    assert np.array_equal(downscale_image(a), [[3, 5], [11, 13]])  # means of 2x2 blocks, rounded half up
    assert downscale_image(np.zeros((5, 7), np.uint8)).shape == (2, 3)
    with pytest.raises(ValueError, match="8-bit grey"):
        downscale_image(np.zeros((4, 4), np.float32))


@pytest.mark.parametrize("mutate, msg", [
    (lambda b: b[:10], "shorter than its"),
    (lambda b: b"XX" + b[2:], "bad magic"),
    (lambda b: b[:HEADER.size] + b[HEADER.size:-5], "payload of"),
    (lambda b: b[:17] + bytes([9]) + b[18:], "unknown compression"),  # byte 17: the compression field
])
def test_decode_rejects_malformed(rng, mutate, msg):
    body = encode_frame(_img(rng))[4:]
    with pytest.raises(FrameError, match=msg):
        decode_frame(mutate(body))


def test_decode_rejects_bad_zlib(rng):
    body = bytearray(encode_frame(_img(rng), compression="zlib")[4:])
    body[HEADER.size + 5:HEADER.size + 15] = b"\x00" * 10
    with pytest.raises(FrameError):
        decode_frame(bytes(body))
    # a zlib bomb: declares 64x48 but inflates to more
    import zlib

    big = zlib.compress(b"\x00" * 100000)
    head = HEADER.pack(b"GF", 1, 0, 0.0, 64, 48, 0, 1, 0, 0)
    with pytest.raises(FrameError, match="declared size"):
        decode_frame(head + big)


def _raw_client(srv):
    s = socket.create_connection(srv.address, timeout=5)
    return s


def _wait(cond, timeout=5.0):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("condition not reached")
        time.sleep(0.005)


@pytest.mark.parametrize("junk, reason", [
    (struct.pack(">I", 2**31) + b"x" * 10, "exceeds"),  # a 2 GiB length header: refused before allocating
    (b"garbage bytes that are not a frame at all", ""),
    (struct.pack(">I", 1000) + b"\x01" * 100, "mid-frame"),  # truncated, then disconnect mid-frame
])
def test_server_survives_malformed_clients(rng, junk, reason):
    got = []
    with GogglesServer(max_frame_bytes=1 << 20, on_frame=got.append) as srv:
        bad = _raw_client(srv)
        bad.sendall(junk)
        bad.close()
        _wait(lambda: srv.stats.malformed == 1)
        assert reason in srv.stats.reasons[0]
        # the server keeps serving: a good client sends and receives
        with GroundClient(*srv.address) as good:
            good.send_image(_img(rng), 1, 2.0)
            _wait(lambda: len(got) == 1)
            _wait(lambda: srv.clients == 1)
            srv.send_image(_img(rng), 0, 3.0)
            assert good.receive().timestamp == 3.0
    assert got[0].camera_id == 1


def test_client_rejects_oversized_and_truncated_frames(rng):
    lst = socket.create_server(("127.0.0.1", 0))

    def serve(payload):
        c, _ = lst.accept()
        c.sendall(payload)
        c.close()

    for payload, msg in ((struct.pack(">I", 2**31), "exceeds"), (encode_frame(_img(rng))[:100], "mid-frame")):
        th = threading.Thread(target=serve, args=(payload,))
        th.start()
        with GroundClient(*lst.getsockname()[:2], max_frame_bytes=1 << 20) as c:
            with pytest.raises(FrameError, match=msg):
                c.receive()
        th.join()
    lst.close()


def test_slow_client_never_blocks_the_sender(rng):
    img = _img(rng, 480, 640)
    with GogglesServer(queue_frames=3) as srv:
        lazy = _raw_client(srv)  # connects and never reads
        lazy.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        _wait(lambda: srv.clients == 1)
        t0 = time.perf_counter()
        for i in range(300):
            srv.send_image(img, 0, float(i))
        assert time.perf_counter() - t0 < 2.0  # 300 x 307 kB would block for ever if sends were synchronous
        assert srv.stats.frames_dropped > 200 and srv.stats.frames_queued == 300
        lazy.close()


def test_ten_thousand_frame_soak_without_memory_growth(rng):
    img = _img(rng, 120, 160)
    with GogglesServer(queue_frames=64, compression="zlib-chunked") as srv, GroundClient(*srv.address) as c:
        _wait(lambda: srv.clients == 1)
        got = [0]

        def recv():
            while got[0] < 10000:
                if c.receive() is None:
                    return
                got[0] += 1

        th = threading.Thread(target=recv, daemon=True)
        th.start()
        tracemalloc.start()
        mem = []
        for i in range(10000):
            srv.send_image(img, 0, float(i))
            while srv.stats.frames_queued - srv.stats.frames_sent > 32:  # pace: lose nothing
                time.sleep(0.0005)
            if i in (1000, 9999):
                mem.append(tracemalloc.get_traced_memory()[0])
        th.join(30)
        tracemalloc.stop()
    assert got[0] == 10000 and srv.stats.frames_dropped == 0
    assert mem[1] - mem[0] < 2_000_000, mem  # no per-frame growth (2 MB over 9,000 frames of 19 kB)
