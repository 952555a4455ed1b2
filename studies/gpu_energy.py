"""Energy per frame on an NVIDIA GPU from NVML's total-energy counter.

For each case (SGM 8 / 4 paths and BM on the EuRoC pair at 640x480, D = 128; a 640x480 frame
into the dense 5 cm grid with device-resident points; the fiducial threshold + labelling) the
case runs back to back for at least ``HPEC_ENERGY_SECONDS`` (default 3 s) between two reads of
``nvmlDeviceGetTotalEnergyConsumption`` (mJ); energy per frame = delta mJ / frames. Idle power is
measured the same way over a sleep of the same length, before the cases, and reported apart
(not subtracted). NVML's counter on H100-class parts is updated from sampled power (Yang et al.,
SC24): runs of seconds keep that error small.

Usage: python3 studies/gpu_energy.py BACKEND OUT.json [DEVICE]   (Taichi: one backend a process)
"""

import json
import os
import sys
import time

import numpy as np


def main(backend, path, device="cuda"):
    import pynvml

    from fiducial_nav import bench as fb
    from hpec import backends, system
    from hpec.ogrid import bench as ob
    from hpec.ogrid.scenes import synthetic_room
    from hpec.profiles.study import _stereo_cases

    secs = float(os.environ.get("HPEC_ENERGY_SECONDS", 3.0))
    rt = backends.get_runtime(backend, device)
    pynvml.nvmlInit()
    h = pynvml.nvmlDeviceGetHandleByIndex(int(rt.device.split(":")[1]) if ":" in rt.device else 0)
    pts, o = synthetic_room()
    cases = _stereo_cases(backend, device)
    cases += [c for c in ob.cases(pts, o, res=0.05, max_range=5.6, backend=backend, device=device,
                                  workload=f"synthetic {pts.shape[0]} points", layout="dense")
              if c.impl == "hpec_dense_resident"]
    cases += fb.kernel_cases(backend, device)
    rows = []
    e0 = pynvml.nvmlDeviceGetTotalEnergyConsumption(h)
    t0 = time.perf_counter()
    time.sleep(secs)
    idle_w = (pynvml.nvmlDeviceGetTotalEnergyConsumption(h) - e0) / 1e3 / (time.perf_counter() - t0)
    base = {"backend": rt.backend, "device": rt.device, "device_name": rt.device_name, "commit": system.commit(),
            "host": system.host(), "timestamp": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    rows.append({**base, "kernel": "gpu", "impl": "idle", "workload": f"sleep {secs} s", "metric": "idle_power",
                 "value": idle_w, "unit": "W"})
    for c in cases:
        st = c.prepare()
        for _ in range(3):
            c.run(st)
        c.sync()
        n = 0
        e0 = pynvml.nvmlDeviceGetTotalEnergyConsumption(h)
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < secs:
            c.run(st)
            n += 1
            if n % 10 == 0:
                c.sync()
        c.sync()
        dt = time.perf_counter() - t0
        de = pynvml.nvmlDeviceGetTotalEnergyConsumption(h) - e0
        for metric, value, unit in (("energy_per_frame", de / n, "mJ"), ("average_power", de / 1e3 / dt, "W"),
                                    ("ms_mean", dt / n * 1e3, "ms"), ("frames", n, "frames")):
            rows.append({**base, "kernel": c.kernel, "impl": c.impl, "workload": c.workload, "metric": metric,
                         "value": float(value), "unit": unit, "basis": "measured (NVML total energy)",
                         "params": json.dumps(c.params, sort_keys=True)})
        print(f"{c.impl:22s} {de / n:10.3f} mJ/frame  {de / 1e3 / dt:7.1f} W  {dt / n * 1e3:9.4f} ms  ({n} frames)")
    print(f"idle {idle_w:.1f} W")
    with open(path, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:])
