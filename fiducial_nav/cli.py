"""The `fiducial-nav` command line: calibrate, track, simulate, target."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fiducial-nav", description="CCC-target relative navigation (Tweddle 2010, ch. 3)")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("calibrate", help="chessboard calibration: camera YAML, RMS and per-image errors")
    c.add_argument("images", nargs="+")
    c.add_argument("--pattern", default="9x6", help="inner corners COLSxROWS (default 9x6)")
    c.add_argument("--square", type=float, required=True, help="square side, metres")
    c.add_argument("-o", "--out", required=True, help="camera YAML to write")
    t = sub.add_parser("track", help="track the target through an image folder or a video; per-frame CSV")
    t.add_argument("source")
    t.add_argument("--camera", required=True, help="camera YAML (fiducial-nav calibrate or OpenCV's)")
    t.add_argument("--target", default=None, help="target YAML (default: the built-in target)")
    t.add_argument("--rate", type=float, default=10.0, help="frames per second of an image folder (default 10)")
    t.add_argument("--backend", default="numpy", choices=("numpy", "taichi", "warp"),
                   help="where detection's threshold and labelling run (numpy: OpenCV)")
    t.add_argument("--device", default="cpu")
    t.add_argument("--compiled", action="store_true",
                   help="a running track's detection (four marker windows), pose and filter step as compiled Warp "
                        "kernels on the CPU: the numpy path's results to rounding, ~3.5x faster")
    t.add_argument("-o", "--out", required=True, help="CSV to write")
    s = sub.add_parser("simulate", help="render a scenario, track it, compare with the truth: CSV and plots")
    from fiducial_nav.track import SCENARIOS

    s.add_argument("--scenario", required=True, choices=sorted(SCENARIOS))
    s.add_argument("--duration", type=float, default=20.0)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("-o", "--out", required=True, help="output folder")
    g = sub.add_parser("target", help="write the target spec (YAML) and a printable SVG and PNG")
    g.add_argument("--spec", default=None, help="target YAML to print (default: the built-in target)")
    g.add_argument("--dpi", type=float, default=300)
    g.add_argument("-o", "--out", required=True, help="output stem (writes STEM.yaml, STEM.svg, STEM.png)")
    return p


def _progress(i, n):
    if sys.stderr.isatty():
        print(f"\r{i}/{n} frames", end="" if i < n else "\n", file=sys.stderr, flush=True)


def _run(args) -> int:
    from fiducial_nav.target import Target

    if args.command == "calibrate":
        from fiducial_nav.calibrate import calibrate, load_images, parse_pattern

        imgs, names = load_images(args.images)
        cal = calibrate(imgs, parse_pattern(args.pattern), args.square, names=names)
        cal.camera.save(args.out)
        k = cal.camera
        print(f"rms reprojection error: {cal.rms_px:.4f} px over {len(cal.per_image_px)} images")
        print(f"fx {k.fx:.3f}  fy {k.fy:.3f}  cx {k.cx:.3f}  cy {k.cy:.3f}  dist {' '.join(f'{v:.6f}' for v in k.dist)}")
        for n, e in cal.per_image_px.items():
            print(f"  {e:.4f} px  {n}")
        for n in cal.rejected:
            print(f"  pattern not found: {n}")
        print(f"wrote {args.out}")
        return 0
    if args.command == "track":
        from fiducial_nav.camera import Camera
        from fiducial_nav.track import Tracker, frames, write_csv

        cam = Camera.load(args.camera)
        tgt = Target.load(args.target) if args.target else Target.default()
        compiled = dict(pose_backend="warp", marker_search="warp", filter_backend="warp") if args.compiled else {}
        tr = Tracker(cam, tgt, backend=args.backend, device=args.device, **compiled)
        rows, ok = [], 0
        for i, (t, img) in enumerate(frames(args.source, args.rate)):
            if img.shape[::-1] != cam.size:
                raise ValueError(f"frame {i}: {img.shape[1]}x{img.shape[0]} but the camera is {cam.size[0]}x{cam.size[1]}")
            r = tr.step(img, t)
            ok += r.status == "ok"
            rows.append(tr.row(r))
            _progress(i + 1, i + 1)
        write_csv(rows, args.out)
        print(f"{len(rows)} frames, target found in {ok}; wrote {args.out}")
        return 0
    if args.command == "simulate":
        from fiducial_nav.track import simulate

        s = simulate(args.scenario, args.out, duration=args.duration, seed=args.seed, progress=_progress)
        print(", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in s.items()))
        print(f"wrote {args.out}/track.csv, summary.csv, errors.png")
        return 0
    tgt = Target.load(args.spec) if args.spec else Target.default()
    tgt.save(args.out + ".yaml")
    svg, png = tgt.save_printable(args.out, dpi=args.dpi)
    print(f"wrote {args.out}.yaml, {svg}, {png}")
    return 0


def main(argv=None) -> int:
    from hpec.cli import run_guarded

    args = build_parser().parse_args(argv)
    return run_guarded("fiducial-nav", lambda: _run(args))


if __name__ == "__main__":
    sys.exit(main())
