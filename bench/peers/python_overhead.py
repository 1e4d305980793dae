#!/usr/bin/env python3
"""bench/peers/python_overhead.py: the time per scan of `ycoo_tracker.Tracker.step` from Python
against `estimator track`'s own median, on one scene (default: the shipped `stop-and-go`, 112
vehicles, about 100 in view, 601 scans at 10 Hz, seed 1).

Both run the same tracker (the default: traffic IMM with JPDA) with the same radar and rate
(the scene's; `--rate-hz` given to both). `estimator track` prints the median wall time of one
`Tracker::step` (reading and writing excluded); from Python each `tracker.step(t_s, xy)` is
timed with `time.perf_counter` around the call, the `(n, 2)` float64 arrays made beforehand, so
the Python time holds the step plus the binding's work (reading the array, releasing and taking
the GIL, making the result's arrays); `Tracks.step_s`, the library's step timed inside the
binding as the CLI times it, splits that into the step itself (in the Python process) and the
binding's work. The two alternate for --rounds rounds; the script prints each round's medians
and the median over rounds of the ratios.

  python3 bench/peers/python_overhead.py [--scene stop-and-go] [--rounds 5] [--json F]
      [--estimator BIN]
"""

import argparse
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

import stonesoup_peer  # noqa: E402  (its CSV reader and cpu_model only; no Stone Soup import)
from stonesoup_adapter import SCENE_RADAR  # noqa: E402

RATE_HZ = {"crossing": 20.0, "highway": 10.0, "intersection": 10.0, "stop-and-go": 10.0,
           "scale-100": 10.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="stop-and-go", choices=sorted(SCENE_RADAR))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--estimator", default=os.environ.get(
        "ESTIMATOR_BIN", str(ROOT / "target/release/estimator")))
    ap.add_argument("--json")
    args = ap.parse_args()
    import ycoo_tracker

    sigma, p_d, clutter = SCENE_RADAR[args.scene]
    rate = RATE_HZ[args.scene]
    with tempfile.TemporaryDirectory() as tmp:
        det, truth, out = (os.path.join(tmp, n) for n in ("det.csv", "truth.csv", "tracks.csv"))
        subprocess.run([args.estimator, "traffic", "export", "--scene", args.scene, "--seed",
                        str(args.seed), "--detections", det, "--truth", truth],
                       check=True, capture_output=True)
        scans = [(t, np.array([[r["x_meas"], r["y_meas"]] for r in rows]).reshape(-1, 2))
                 for t, rows in stonesoup_peer.read_scans(det, ["x_meas", "y_meas"])]
        rounds = []
        for k in range(args.rounds):
            r = subprocess.run([args.estimator, "track", "--input", det, "--output", out,
                                "--meas-sigma-m", str(sigma), "--p-detect", str(p_d),
                                "--clutter-per-scan", str(clutter), "--rate-hz", str(rate)],
                               check=True, capture_output=True, text=True)
            m = re.search(r"time per scan: median ([0-9.]+) us", r.stderr)
            cli_us = float(m.group(1))
            tracker = ycoo_tracker.Tracker(sigma, p_d, clutter, rate_hz=rate)
            times, lib_times, n_tracks = [], [], []
            for t, xy in scans:
                t0 = time.perf_counter()
                tracks = tracker.step(t, xy)
                times.append(time.perf_counter() - t0)
                lib_times.append(tracks.step_s)
                n_tracks.append(len(tracks))
            py_us = statistics.median(times) * 1e6
            lib_us = statistics.median(lib_times) * 1e6
            binding_us = statistics.median(a - b for a, b in zip(times, lib_times)) * 1e6
            rounds.append({"cli_median_us": cli_us, "python_median_us": py_us,
                           "library_in_python_median_us": lib_us,
                           "binding_median_us": binding_us, "ratio": py_us / cli_us})
            print(f"round {k + 1}: estimator track {cli_us:.1f} us, Tracker.step from Python "
                  f"{py_us:.1f} us per scan (median; of it the library's step {lib_us:.1f} us, "
                  f"the binding {binding_us:.1f} us), ratio {py_us / cli_us:.3f}", flush=True)
    ratio = statistics.median(r["ratio"] for r in rounds)
    binding = statistics.median(r["binding_median_us"] for r in rounds)
    summary = {"scene": args.scene, "seed": args.seed, "scans": len(scans),
               "median_confirmed_tracks": statistics.median(n_tracks),
               "median_detections": statistics.median(len(xy) for _, xy in scans),
               "rounds": rounds, "median_ratio": ratio, "median_binding_us": binding,
               "machine": f"{stonesoup_peer.cpu_model()}, {os.cpu_count()} CPUs, load average "
                          f"{os.getloadavg()[0]:.2f}"}
    print(f"{args.scene}: {len(scans)} scans, median {summary['median_detections']:.0f} "
          f"detections and {summary['median_confirmed_tracks']:.0f} confirmed tracks per scan; "
          f"Python / CLI median time per scan {ratio:.3f}, the binding's own work {binding:.1f} us "
          f"(medians of {args.rounds} rounds); "
          f"{summary['machine']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=1)


if __name__ == "__main__":
    main()
