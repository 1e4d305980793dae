#!/usr/bin/env python3
"""bench/peers/stonesoup_adapter.py: Stone Soup's JPDA and this project's tracker in one Stone
Soup script.

One scene's detections (default: the shipped `crossing`, seed 1, exported with the `estimator`
binary) go through two Stone Soup trackers, driven by the same loop (`for time, tracks in
tracker`, each `next()` timed):

  stonesoup-jpda  Stone Soup 1.9.1's JPDA, built by bench/peers/stonesoup_peer.py's make_tracker
                  (constant-velocity Kalman filter, PDAHypothesiser with the scene's P_D and
                  clutter density, MultiMeasurementInitiator, UpdateTimeStepsDeleter; one
                  configuration: --q, --min-points, --delete-steps);
  ycoo            ycoo_tracker.stonesoup.YcooTracker, the project's default tracker (traffic IMM
                  with JPDA), told the same sensor parameters.

Both are scored by Stone Soup's own metric manager with its GOSPAMetric (c 5 m, p 1, alpha 2,
positions [0, 2] of the [x, vx, y, vy] states) against the truth, and the script prints mean
GOSPA and the median and p99 time per scan side by side; --plot F saves GOSPA and time per scan
over the scene, and the tracks of both, to a PNG; --json F writes the numbers.

  python3 bench/peers/stonesoup_adapter.py --plot out.png [--scene crossing] [--seed 1]
      [--detections F --truth G --sigma-m S --p-detect P --clutter-per-scan C]
      [--estimator BIN] [--max-scans N] [--json F]

Needs numpy, matplotlib, stonesoup==1.9.1 and ycoo-tracker (pip install
'./estimator/ycoo-tracker[stonesoup]'); the `estimator` binary for --scene.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

import stonesoup_peer  # noqa: E402  (the peer's readers and its Stone Soup tracker)

#: The radar of each shipped scene (`estimator traffic list`): sigma m, P_D, clutter per scan.
SCENE_RADAR = {"crossing": (0.3, 0.9, 8.0), "highway": (0.5, 0.95, 20.0),
               "intersection": (0.5, 0.9, 10.0), "stop-and-go": (0.5, 0.9, 10.0),
               # 100 vehicles on 100 x 2500 m^2, 1e-5 clutter per m^2 and scan.
               "scale-100": (0.5, 0.95, 2.5)}


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="crossing", choices=sorted(SCENE_RADAR))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--detections", help="a detections CSV instead of --scene (needs --truth)")
    ap.add_argument("--truth")
    ap.add_argument("--sigma-m", type=float)
    ap.add_argument("--p-detect", type=float)
    ap.add_argument("--clutter-per-scan", type=float)
    ap.add_argument("--estimator", default=os.environ.get(
        "ESTIMATOR_BIN", str(ROOT / "target/release/estimator")))
    ap.add_argument("--q", type=float, default=2.0, help="Stone Soup's CV noise, m^2/s^3")
    ap.add_argument("--min-points", type=int, default=3)
    ap.add_argument("--delete-steps", type=int, default=5)
    ap.add_argument("--max-scans", type=int, default=0, help="only the first N scans (0: all)")
    ap.add_argument("--plot", help="PNG to write")
    ap.add_argument("--json", help="JSON to write")
    args = ap.parse_args(argv)
    if (args.detections is None) != (args.truth is None):
        ap.error("--detections and --truth go together")
    return args


def detector_class():
    """A Stone Soup DetectionReader over scans already read (as the peer script feeds them)."""
    from stonesoup.base import Property
    from stonesoup.buffered_generator import BufferedGenerator
    from stonesoup.reader.base import DetectionReader
    from stonesoup.types.detection import Detection

    class Scans(DetectionReader):
        scans: list = Property(doc="(t_s, [row dict]) per scan")
        model: object = Property(doc="the measurement model of every detection")

        @BufferedGenerator.generator_method
        def detections_gen(self):
            for t_s, rows in self.scans:
                ts = stonesoup_peer.stamp(t_s)
                yield ts, {Detection(np.array([[r["x_meas"]], [r["y_meas"]]]), timestamp=ts,
                                     measurement_model=self.model) for r in rows}
    return Scans


def run(tracker, n_scans):
    """The one loop both trackers go through: (every track seen, times per scan, GOSPA input)."""
    seen = {}
    times = []
    it = iter(tracker)
    for _ in range(n_scans):
        t0 = time.perf_counter()
        _, tracks = next(it)
        times.append(time.perf_counter() - t0)
        for tr in tracks:
            seen[id(tr)] = tr
    return list(seen.values()), times


def truth_paths(path):
    from stonesoup.types.groundtruth import GroundTruthPath, GroundTruthState
    paths = {}
    for t_s, rows in stonesoup_peer.read_scans(path, ["id", "x", "y", "v", "psi"]):
        for r in rows:
            vx, vy = r["v"] * np.cos(r["psi"]), r["v"] * np.sin(r["psi"])
            paths.setdefault(int(r["id"]), GroundTruthPath()).append(GroundTruthState(
                [[r["x"]], [vx], [r["y"]], [vy]], timestamp=stonesoup_peer.stamp(t_s)))
    return list(paths.values())


def gospa_per_time(tracks, truths, until):
    """Stone Soup's GOSPAMetric through its metric manager: {timestamp: distance}."""
    from stonesoup.measures import Euclidean
    from stonesoup.metricgenerator.manager import SimpleManager
    from stonesoup.metricgenerator.ospametric import GOSPAMetric
    manager = SimpleManager(generators=[GOSPAMetric(c=5.0, p=1.0,
                                                    measure=Euclidean(mapping=[0, 2]))])
    cut = []
    for path in truths:
        states = [s for s in path if s.timestamp <= until]
        if states:
            cut.append(type(path)(states))
    manager.add_data(groundtruth_paths=cut, tracks=tracks)
    metrics = manager.generate_metrics()
    per_time = next(m for m in metrics.values() if m.title == "GOSPA Metrics").value
    return {m.timestamp: float(m.value["distance"]) for m in per_time}


def p99(values):
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(np.ceil(0.99 * len(s))) - 1))]


def plot(path, results, truths):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    t0 = None
    for name, r in results.items():
        stamps = sorted(r["gospa"])
        t0 = t0 or stamps[0]
        axes[0].plot([(s - t0).total_seconds() for s in stamps], [r["gospa"][s] for s in stamps],
                     lw=0.8, label=f"{name}: mean {r['mean_gospa_m']:.3f} m")
        axes[1].semilogy(np.arange(len(r["times_s"])), np.array(r["times_s"]) * 1e3, lw=0.6,
                         label=f"{name}: median {r['median_s_per_scan'] * 1e3:.3g} ms")
    axes[0].set(xlabel="t, s", ylabel="GOSPA, m (c 5 m, p 1)", title="GOSPA per scan")
    axes[1].set(xlabel="scan", ylabel="time per scan, ms", title="next(tracker)")
    for path_ in truths:
        xy = np.array([[s.state_vector[0, 0], s.state_vector[2, 0]] for s in path_])
        axes[2].plot(xy[:, 0], xy[:, 1], color="0.8", lw=3)
    for (name, r), colour in zip(results.items(), ("tab:blue", "tab:orange")):
        for k, tr in enumerate(r["tracks"]):
            xy = np.array([[s.state_vector[0, 0], s.state_vector[2, 0]] for s in tr])
            axes[2].plot(xy[:, 0], xy[:, 1], color=colour, lw=0.7,
                         label=name if k == 0 else None)
    axes[2].set(xlabel="x, m", ylabel="y, m", title="truth (grey) and tracks", aspect="equal")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    args = parse_args(argv)
    from stonesoup.models.measurement.linear import LinearGaussian
    from ycoo_tracker.stonesoup import YcooTracker

    with tempfile.TemporaryDirectory() as tmp:
        if args.detections:
            det, truth = args.detections, args.truth
        else:
            det, truth = os.path.join(tmp, "det.csv"), os.path.join(tmp, "truth.csv")
            subprocess.run([args.estimator, "traffic", "export", "--scene", args.scene,
                            "--seed", str(args.seed), "--detections", det, "--truth", truth],
                           check=True, capture_output=True)
        sigma, p_d, clutter = SCENE_RADAR.get(args.scene, (None, None, None))
        sigma = args.sigma_m if args.sigma_m is not None else sigma
        p_d = args.p_detect if args.p_detect is not None else p_d
        clutter = args.clutter_per_scan if args.clutter_per_scan is not None else clutter
        if None in (sigma, p_d, clutter):
            sys.exit("stonesoup_adapter.py: --detections needs --sigma-m, --p-detect and "
                     "--clutter-per-scan")
        scans = stonesoup_peer.read_scans(det, ["x_meas", "y_meas"])
        truths = truth_paths(truth)
    if args.max_scans > 0:
        scans = scans[:args.max_scans]
    # The clutter density: clutter per scan over the detections' bounding box (as
    # bench/peers/stonesoup.sh without a stated field of view).
    xy = np.array([[r["x_meas"], r["y_meas"]] for _, rows in scans for r in rows])
    area = float(np.ptp(xy[:, 0]) * np.ptp(xy[:, 1]))
    Scans = detector_class()
    model = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.diag([sigma ** 2] * 2))
    cfg = {"association": "jpda", "q": args.q, "gate": "99", "min_points": args.min_points,
           "delete_steps": args.delete_steps}
    trackers = {
        "stonesoup-jpda": stonesoup_peer.make_tracker(scans, sigma, cfg, p_d, clutter / area),
        "ycoo": YcooTracker(detector=Scans(scans, model), sigma_m=sigma, p_detect=p_d,
                            clutter_per_scan=clutter, epoch=stonesoup_peer.START),
    }
    until = stonesoup_peer.stamp(scans[-1][0])
    results = {}
    for name, tracker in trackers.items():
        tracks, times = run(tracker, len(scans))
        g = gospa_per_time(tracks, truths, until)
        results[name] = {"tracks": tracks, "times_s": times, "gospa": g,
                         "mean_gospa_m": statistics.fmean(g.values()),
                         "median_s_per_scan": statistics.median(times),
                         "p99_s_per_scan": p99(times)}
        print(f"{name:15s} mean GOSPA {results[name]['mean_gospa_m']:.3f} m, time per scan "
              f"median {results[name]['median_s_per_scan'] * 1e3:.4f} ms, p99 "
              f"{results[name]['p99_s_per_scan'] * 1e3:.4f} ms, {len(tracks)} tracks",
              flush=True)
    ss, ours = results["stonesoup-jpda"], results["ycoo"]
    speedup = ss["median_s_per_scan"] / ours["median_s_per_scan"]
    print(f"{args.scene if not args.detections else det}, {len(scans)} scans: ycoo / Stone Soup "
          f"JPDA GOSPA {ours['mean_gospa_m'] / ss['mean_gospa_m']:.3f}, {speedup:.0f}x faster "
          f"per scan (median); machine: {stonesoup_peer.cpu_model()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}")
    if args.plot:
        plot(args.plot, results, truths)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scene": args.scene, "seed": args.seed, "scans": len(scans),
                       "stonesoup_jpda": {"q": args.q, "min_points": args.min_points,
                                          "delete_steps": args.delete_steps},
                       "machine": f"{stonesoup_peer.cpu_model()}, {os.cpu_count()} CPUs",
                       "results": {n: {k: r[k] for k in ("mean_gospa_m", "median_s_per_scan",
                                                         "p99_s_per_scan")}
                                   for n, r in results.items()},
                       "speedup_median": speedup}, f, indent=1)


if __name__ == "__main__":
    main()
