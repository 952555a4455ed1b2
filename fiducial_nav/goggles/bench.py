"""`hpec bench network`: two 640x480 8-bit frames at 10 Hz over loopback TCP, per compression.

For each configuration (none, zlib whole frame, zlib in 10 kB chunks) a :class:`GogglesServer`
streams EuRoC pairs (cam0 and cam1, centre-cropped to 640x480) to a :class:`GroundClient` in
another thread for ``seconds``; rows: ``achieved_fps`` (images received per second),
``bytes_per_s`` (Mbit/s on the wire), ``compression_ratio`` (wire / raw, the thesis' assumed
~50 %), ``compress_ms`` and ``decompress_ms`` per image (median over the EuRoC frames, timed
apart, one thread), ``dropped``; plus ``max_fps``: the same stream unthrottled (how much
headroom the link and the codec leave). The thesis' budget, 802.11g at 23 Mbit/s, is in the
workload text for comparison.
"""

from __future__ import annotations

import json
import threading
import time
from datetime import datetime, timezone

import numpy as np

from fiducial_nav.goggles.network import COMPRESSION, GogglesServer, GroundClient, decode_frame, encode_frame


def euroc_images():
    import cv2

    from hpec.stereo.data import data_dir

    mav0 = data_dir() / "euroc_v1_01" / "mav0"
    out = []
    for f in sorted((mav0 / "cam0" / "data").glob("*.png")):
        pair = [cv2.imread(str(mav0 / c / "data" / f.name), cv2.IMREAD_GRAYSCALE) for c in ("cam0", "cam1")]
        if any(p is None for p in pair):
            continue
        x0 = (pair[0].shape[1] - 640) // 2
        out.append([np.ascontiguousarray(p[:480, x0 : x0 + 640]) for p in pair])
    if not out:
        raise FileNotFoundError(f"no EuRoC pairs under {mav0} (set HPEC_DATA)")
    return out


def _stream(pairs, compression, seconds, rate_hz):
    with GogglesServer(compression=compression, queue_frames=4) as srv:
        cl = GroundClient(*srv.address, timeout=5.0)
        got = {"n": 0, "bytes": 0, "t_last": None}

        def recv():
            while True:
                try:
                    f = cl.receive()
                except OSError:
                    return
                if f is None:
                    return
                got["n"] += 1
                got["bytes"] += f.wire_bytes
                got["t_last"] = time.perf_counter()

        th = threading.Thread(target=recv, daemon=True)
        th.start()
        while srv.clients == 0:
            time.sleep(0.001)
        t0 = time.perf_counter()
        k = 0
        while time.perf_counter() - t0 < seconds:
            if rate_hz:
                delay = t0 + k / rate_hz - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            left, right = pairs[k % len(pairs)]
            srv.send_image(left, 0, k / (rate_hz or 1))
            srv.send_image(right, 1, k / (rate_hz or 1))
            k += 1
        deadline = time.perf_counter() + 5
        while got["n"] + srv.stats.frames_dropped < 2 * k and time.perf_counter() < deadline:
            time.sleep(0.002)
        elapsed = (got["t_last"] or time.perf_counter()) - t0
        cl.close()
        return {"sent": 2 * k, "received": got["n"], "bytes": got["bytes"], "elapsed": elapsed,
                "dropped": srv.stats.frames_dropped}


def rows(seconds: float = 3.0, rate_hz: float = 10.0, max_seconds: float = 1.0) -> list[dict]:
    from hpec import system

    pairs = euroc_images()
    imgs = [im for p in pairs for im in p]
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    base = {"kernel": "network", "backend": "python", "device": "loopback", "device_name": system.cpu_model(),
            "commit": system.commit(), "host": system.host(), "timestamp": stamp, "threads": 1,
            "versions": json.dumps(system.package_versions(("numpy",)), sort_keys=True)}
    out = []

    def row(impl, workload, metric, value, unit, repeats, params):
        out.append({**base, "impl": impl, "workload": workload, "metric": metric, "value": float(value), "unit": unit,
                    "repeats": repeats, "min": float(value), "max": float(value), "iqr": 0.0,
                    "params": json.dumps(params, sort_keys=True)})

    for comp in COMPRESSION:
        params = {"compression": comp, "chunk_bytes": 10240 if comp == "zlib-chunked" else None, "zlib_level": 6,
                  "rate_hz": rate_hz, "seconds": seconds, "images": len(imgs)}
        wl = f"2 x 640x480 8-bit EuRoC frames at {rate_hz:g} Hz over loopback (802.11g budget: 23 Mbit/s)"
        enc, dec, sizes = [], [], []
        for im in imgs:
            t0 = time.perf_counter()
            b = encode_frame(im, 0, 0.0, comp)
            t1 = time.perf_counter()
            decode_frame(b[4:])
            t2 = time.perf_counter()
            enc.append(t1 - t0)
            dec.append(t2 - t1)
            sizes.append(len(b))
        s = _stream(pairs, comp, seconds, rate_hz)
        m = _stream(pairs, comp, max_seconds, 0)
        row(comp, wl, "achieved_fps", s["received"] / s["elapsed"], "frames/s", s["received"], params)
        row(comp, wl, "bytes_per_s", s["bytes"] * 8 / s["elapsed"] / 1e6, "Mbit/s", s["received"], params)
        row(comp, wl, "compression_ratio", 100 * np.mean(sizes) / (640 * 480), "% of raw", len(imgs), params)
        row(comp, wl, "compress_ms", 1e3 * np.median(enc), "ms", len(imgs), params)
        row(comp, wl, "decompress_ms", 1e3 * np.median(dec), "ms", len(imgs), params)
        row(comp, wl, "dropped", s["dropped"], "frames", s["sent"], params)
        row(comp, wl.replace(f"at {rate_hz:g} Hz", "unthrottled"), "max_fps", m["received"] / m["elapsed"], "frames/s",
            m["received"], {**params, "rate_hz": None, "seconds": max_seconds})
    return out
