"""SPHERES link (protocol, corrupt input, simulated satellite), Optics schedule, the user loop."""

import socket
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from fiducial_nav.goggles import loop
from fiducial_nav.goggles.optics import init_two_cameras
from fiducial_nav.goggles.spheres import (CTRL, GYRO, STATE, Parser, SimParams, Spheres, init_spheres, link_pair,
                                          pack)

ROOT = Path(__file__).resolve().parents[2]


def test_parser_skips_corrupt_truncated_and_unknown_messages():
    p = Parser()
    good = pack(GYRO, 1, 1.5, 0.1, 0.2, 0.3)
    bad = bytearray(good)
    bad[8] ^= 0x55  # payload byte: checksum fails
    unknown = bytes([0x7E, 0, 1, 99, (0 + 1 + 99) & 0xFF])
    wrong_len = bytes([0x7E, 1, 1, GYRO, 7, (1 + 1 + GYRO + 7) & 0xFF])
    stream = b"noise" + bytes(bad) + unknown + wrong_len + good
    out = p.feed(stream[:-6]) + p.feed(stream[-6:])  # the last message arrives in two pieces
    assert [m[0] for m in out] == [GYRO] and out[0][2][0] == 1.5
    s = p.stats
    assert (s.bad_checksum, s.unknown_id, s.bad_length, s.messages) == (1, 1, 1, 1)
    assert s.skipped_bytes >= 5


@pytest.mark.parametrize("link", ["socket", "pty"])
def test_simulated_satellite_over_a_link(link):
    sp, sim = init_spheres(link=link, params=SimParams(duration=0.6, start_delay=0.1))
    try:
        assert sp.wait_test_start(2) and sp.test_number == 1
        sp.send_ctrl("force_inertial", [0.2, 0, 0])
        time.sleep(0.3)
        t, p, v, q, w = sp.latest_state()
        assert t > 0 and v[0] > 0.005 and abs(np.linalg.norm(q) - 1) < 1e-5
        assert sp.latest_gyro() is not None
        deadline = time.monotonic() + 3
        while not sp.test_terminated() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sp.test_terminated() and sp.terminate_reason == 0
        assert sp.stats.bad_checksum == 0 and sp.stats.messages > 10
    finally:
        sp.close()
        sim.close()


def test_corrupted_message_on_the_link_is_counted_and_the_link_keeps_working():
    a, b = link_pair("socket")
    sp = Spheres(a)
    try:
        msg = bytearray(pack(STATE, 1, 1.0, *range(13)))
        msg[-1] ^= 0xFF
        b.send(bytes(msg) + b"\x7e\x7e junk")
        b.send(pack(STATE, 1, 2.0, *range(13)))
        deadline = time.monotonic() + 2
        while sp.latest_state() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        assert sp.latest_state()[0] == 2.0 and sp.stats.bad_checksum >= 1
    finally:
        sp.close()
        b.close()


def test_a_closed_pty_end_never_reads_the_descriptor_reused_after_it():
    """A reader still waiting on a pty end when the end is closed must not wake on the other
    end's hang-up and read the fresh socket that got the same descriptor number (CI hung on
    this once: the next test's bytes were stolen and its recv waited for ever)."""
    for _ in range(20):
        m, s = link_pair("pty")
        number = m.fd
        got = []
        t = threading.Thread(target=lambda: got.append(m.recv(4096)), daemon=True)
        t.start()
        time.sleep(0.02)  # the reader waits in select
        m.close()
        a, b = socket.socketpair()  # lowest free numbers: the pty's, if it was released
        if a.fileno() == number:  # bytes for the socket that may hold the pty's old number
            a, b = b, a
        a.sendall(b"hello")
        s.close()  # hang-up on the pty: a stale reader would wake now and read `b`
        t.join(2)
        b.settimeout(2)
        try:
            assert not t.is_alive() and got == [b""] and b.recv(100) == b"hello"
        finally:
            a.close()
            b.close()


def test_send_ctrl_validates():
    a, b = link_pair("socket")
    b.s.settimeout(5)
    sp = Spheres(a)
    with pytest.raises(ValueError, match="mode must be"):
        sp.send_ctrl("warp_drive", [0, 0, 0])
    with pytest.raises(ValueError, match="3 or 6 finite"):
        sp.send_ctrl("force_body", [0, np.nan, 0])
    sp.send_ctrl("position", [1, 2, 3])
    got = Parser().feed(b.recv(100))
    assert got[0][0] == CTRL and got[0][2][:4] == (0, 1.0, 2.0, 3.0)
    sp.close()
    b.close()


def test_optics_schedule_counts_late_and_dropped():
    # the Goggles' 10 Hz: a stall of the test machine under a period (100 ms) drops no tick (at
    # 50 Hz a 20 ms hiccup of a loaded CI machine did), and lateness is counted from here on
    o = init_two_cameras(lambda t: (np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.uint8)), rate_hz=10)
    with pytest.raises(RuntimeError, match="start"):
        o.capture_two_images()
    o.start()
    ticks = [o.capture_two_images().tick for _ in range(3)]
    assert np.allclose(np.diff(ticks), 0.1)
    late = o.stats.late
    time.sleep(0.35)  # miss two ticks, and serve the next one ~50 ms after it
    f = o.capture_two_images()
    assert o.stats.dropped >= 2 and o.stats.late == late + 1 and f.index >= 5
    o.close()


def test_optics_euroc_folder(shared_data):
    o = init_two_cameras(shared_data("euroc_v1_01"), rate_hz=40)
    o.start()
    frames = []
    while (f := o.capture_two_images()) is not None:
        frames.append(f)
    assert len(frames) >= 20 and frames[0].left.shape == (480, 752)
    assert all(abs(f.t_left - f.t_right) < 1e-3 for f in frames)
    with pytest.raises(ValueError, match="no such folder"):
        init_two_cameras("/no/such/place")


def test_hold_position_example_converges():
    """The example user program holds 1 m from the target; the test ends when the satellite
    terminates it (a 10 s simulated test in real time)."""
    user = loop.load_user_code(ROOT / "fiducial_nav" / "goggles" / "examples" / "hold_position.py")
    sp, sim = init_spheres(params=SimParams(duration=10.0), p0=(0.05, -0.03, -1.25))
    source, cam = loop.render_sim_source(sim, supersample=1)
    ctx = loop.Context(init_two_cameras(source, rate_hz=10), sp, None, cam, sim)
    s = loop.run(user, ctx)
    # every tick of the 10 s at 10 Hz is either served or counted dropped (a loaded machine drops some)
    assert s.ended == "terminated" and s.frames + s.dropped >= 90 and s.frames >= 30 and s.controls >= 30, s
    e = ctx.state["errors"]
    assert e[0] > 0.2 and e[-1] < 0.03, (e[0], e[-1])


def test_ten_thousand_iteration_loop_without_memory_growth():
    class User:
        def step(self, ctx, frame):
            return "force_body", [0.0, 0.0, 0.0]

    img = np.zeros((8, 8), np.uint8)
    sp, sim = init_spheres(params=SimParams(duration=1000.0, start_delay=0.0))
    ctx = loop.Context(init_two_cameras(lambda t: (img, img), rate_hz=1000), sp, None, None, sim)
    tracemalloc.start()
    u = User()
    loop.run(u, ctx, max_frames=1000)
    m0 = tracemalloc.get_traced_memory()[0]
    sp2, sim2 = init_spheres(params=SimParams(duration=1000.0, start_delay=0.0))
    ctx2 = loop.Context(init_two_cameras(lambda t: (img, img), rate_hz=1000), sp2, None, None, sim2)
    s = loop.run(u, ctx2, max_frames=10000)
    m1 = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert s.frames == 10000 and s.ended == "max frames"
    # the loop keeps per-frame timings (8 B each); anything else growing per frame would show
    assert m1 - m0 < 10000 * 8 * 4 + 500_000, (m0, m1)


def test_cli_run_and_errors(capsys, tmp_path):
    from fiducial_nav.goggles.cli import main

    assert main(["run", str(tmp_path / "nope.py"), "--optics", "render-sim"]) == 1
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.py"
    bad.write_text("x = 1\n")
    assert main(["run", str(bad), "--optics", "render-sim"]) == 1
    assert "defines step" in capsys.readouterr().err
    assert main(["run", str(bad), "--optics", "render-sim", "--start", "1,2"]) == 1


def test_optics_video_files(tmp_path, rng):
    import cv2

    paths = []
    for name in ("l.avi", "r.avi"):
        w = cv2.VideoWriter(str(tmp_path / name), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48), isColor=False)
        assert w.isOpened()
        for k in range(6):
            w.write(np.full((48, 64), 40 * k, np.uint8))
        w.release()
        paths.append(str(tmp_path / name))
    o = init_two_cameras("video:" + ",".join(paths), rate_hz=100)
    o.start()
    frames = []
    while (f := o.capture_two_images()) is not None:
        frames.append(f)
    o.close()
    assert len(frames) == 6 and frames[0].left.shape == (48, 64)
    assert [int(round(f.left.mean() / 40)) for f in frames] == list(range(6))
    with pytest.raises(ValueError, match="cannot open"):
        init_two_cameras("video:" + str(tmp_path / "none.avi") + "," + paths[1])


def test_ground_station_cli_receives_and_saves(tmp_path, rng, capsys):
    import threading

    from fiducial_nav.goggles.cli import main
    from fiducial_nav.goggles.network import GogglesServer

    img = rng.integers(0, 256, (48, 64)).astype(np.uint8)
    with GogglesServer(compression="zlib-chunked") as srv:
        def feed():
            t0 = time.monotonic()
            while srv.clients == 0 and time.monotonic() - t0 < 5:
                time.sleep(0.005)
            for i in range(20):
                srv.send_image(img, i % 2, float(i))
                time.sleep(0.01)
            time.sleep(0.2)
            srv.close()

        th = threading.Thread(target=feed)
        th.start()
        assert main(["ground", "--port", str(srv.address[1]), "--save", str(tmp_path / "frames")]) == 0
        th.join()
    out = capsys.readouterr().out
    assert "received 20 frames" in out
    saved = sorted((tmp_path / "frames").glob("*.png"))
    assert len(saved) == 20
    import cv2

    assert np.array_equal(cv2.imread(str(saved[0]), cv2.IMREAD_GRAYSCALE), img)


def test_cli_run_prints_the_summary(capsys):
    from fiducial_nav.goggles.cli import main

    ex = str(ROOT / "fiducial_nav" / "goggles" / "examples" / "hold_position.py")
    assert main(["run", ex, "--optics", "render-sim", "--duration", "2", "--serve", "0", "--link", "pty"]) == 0
    out = capsys.readouterr().out
    assert "ended: terminated" in out and "loop ms: p50" in out and "SPHERES link: messages" in out
    assert "serving images on 127.0.0.1:" in out


def test_user_code_on_recorded_data(tmp_path, capsys, shared_data):
    """The same loop over the recorded EuRoC frames: it ends when the recording does."""
    from fiducial_nav.goggles.cli import main

    user = tmp_path / "brightness.py"
    user.write_text("def step(ctx, frame):\n"
                    "    ctx.state.setdefault('means', []).append(float(frame.left.mean()))\n"
                    "    return 'force_body', [0.0, 0.0, 0.0]\n"
                    "def finish(ctx):\n"
                    "    print('mean brightness', round(sum(ctx.state['means']) / len(ctx.state['means']), 1))\n")
    assert main(["run", str(user), "--optics", str(shared_data("euroc_v1_01")), "--rate", "20"]) == 0
    out = capsys.readouterr().out
    assert "ended: source exhausted" in out and "mean brightness" in out
