"""The `goggles` command line: run a user program (Algorithm 1), or be the ground station."""

from __future__ import annotations

import argparse
import sys
import time


def build_parser():
    p = argparse.ArgumentParser(prog="goggles", description="SPHERES Goggles: user-code loop and ground station")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a user program: capture, step, control, stream until the test ends")
    r.add_argument("usercode")
    r.add_argument("--optics", required=True,
                   help="render-sim (the target rendered from the simulated satellite), a EuRoC folder, "
                        "video:LEFT,RIGHT or camera:I,J")
    r.add_argument("--spheres", default="sim", choices=("sim",))
    r.add_argument("--link", default="socket", choices=("socket", "pty"), help="byte stream to the satellite")
    r.add_argument("--rate", type=float, default=10.0, help="frames per second (default 10)")
    r.add_argument("--duration", type=float, default=30.0, help="simulated test length, s (default 30)")
    r.add_argument("--start", default="0.05,-0.03,-1.25", help="the satellite's start position x,y,z (m)")
    r.add_argument("--serve", type=int, default=None, metavar="PORT", help="stream images to ground stations")
    r.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    r.add_argument("--stream-every", type=int, default=1, help="send every k-th left image, downscaled")
    r.add_argument("--compression", default="zlib-chunked", choices=("none", "zlib", "zlib-chunked"))
    g = sub.add_parser("ground", help="receive frames from the Goggles; count, show rates, optionally save")
    g.add_argument("--host", default="127.0.0.1")
    g.add_argument("--port", type=int, required=True)
    g.add_argument("--save", default=None, metavar="DIR", help="write each frame as a PNG here")
    g.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until closed)")
    g.add_argument("--max-frame-bytes", type=int, default=64 * 1024 * 1024)
    return p


def _floats(text, n, what):
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(v) != n:
        raise ValueError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return v


def _run(args) -> int:
    from fiducial_nav.goggles import loop
    from fiducial_nav.goggles.network import GogglesServer
    from fiducial_nav.goggles.optics import init_two_cameras
    from fiducial_nav.goggles.spheres import SimParams, init_spheres

    user = loop.load_user_code(args.usercode)
    spheres, sim = init_spheres(args.spheres, link=args.link, params=SimParams(duration=args.duration),
                                p0=_floats(args.start, 3, "--start"))
    camera = None
    try:
        if args.optics == "render-sim":
            source, camera = loop.render_sim_source(sim)
        else:
            source = args.optics
        optics = init_two_cameras(source, rate_hz=args.rate)
        server = GogglesServer(args.host, args.serve, compression=args.compression) if args.serve is not None else None
    except Exception:
        spheres.close()
        sim.close()
        raise
    if server is not None:
        print(f"serving images on {server.address[0]}:{server.address[1]}", flush=True)
    ctx = loop.Context(optics, spheres, server, camera, sim)
    s = loop.run(user, ctx, stream_every=args.stream_every if server is not None else 0)
    for line in s.lines():
        print(line)
    if server is not None:
        st = server.stats
        print(f"network: {st.frames_sent} frames sent to {st.clients_accepted} client(s), {st.frames_dropped} dropped, "
              f"{st.bytes_sent / 1e6:.2f} MB")
    return 0 if s.ended in ("terminated", "source exhausted") else 1


def _ground(args) -> int:
    from pathlib import Path

    from fiducial_nav.goggles.network import GroundClient

    out = Path(args.save) if args.save else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    c = GroundClient(args.host, args.port, max_frame_bytes=args.max_frame_bytes, timeout=None)
    t0 = last = time.monotonic()
    n_last, b_last = 0, 0
    try:
        while args.seconds is None or time.monotonic() - t0 < args.seconds:
            f = c.receive()
            if f is None:
                break
            if out:
                import cv2

                cv2.imwrite(str(out / f"cam{f.camera_id}_{c.frames:06d}.png"), f.image)
            now = time.monotonic()
            if now - last >= 1.0:
                print(f"{c.frames} frames, {(c.frames - n_last) / (now - last):.1f} frames/s, "
                      f"{(c.bytes - b_last) * 8 / 1e6 / (now - last):.2f} Mbit/s", flush=True)
                last, n_last, b_last = now, c.frames, c.bytes
    finally:
        c.close()
    dt = max(time.monotonic() - t0, 1e-9)
    print(f"received {c.frames} frames, {c.bytes / 1e6:.2f} MB in {dt:.1f} s ({c.frames / dt:.1f} frames/s)")
    return 0


def main(argv=None) -> int:
    from hpec.cli import run_guarded

    args = build_parser().parse_args(argv)
    # FrameError is a ValueError: its message prints alone
    return run_guarded("goggles", lambda: _run(args) if args.command == "run" else _ground(args))


if __name__ == "__main__":
    sys.exit(main())
