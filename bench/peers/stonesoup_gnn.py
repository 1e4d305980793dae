#!/usr/bin/env python3
"""bench/peers/stonesoup_gnn.py: the Stone Soup yardstick for `estimator track`.

Subcommands (bench/peers/stonesoup.sh drives them):

  track --detections F --out-dir D --meas-sigma-m S [--grid default|single] [--json F]
        [--shard K/N]
      Stone Soup's GNN multi-target tracker over a detections CSV (t,x_meas,y_meas; our format,
      NaN rows = no detection): a constant-velocity Kalman filter (CombinedLinearGaussian-
      TransitionModel of two ConstantVelocity), LinearGaussian position measurements,
      GNNWith2DAssignment over a DistanceHypothesiser (Mahalanobis), a MultiMeasurementInitiator
      (tentative tracks held until `min_points` updates) and an UpdateTimeStepsDeleter, run by
      stonesoup.tracker.simple.MultiTargetTracker. Every configuration of the grid
          q (ConstantVelocity noise_diff_coeff, m^2/s^3) in {0.5, 2, 8}
          gate (missed_distance = sqrt(chi2 quantile, 2 dof)) in {99 %, 99.9 %}
          min_points in {2, 3}
          deleter time_steps_since_update in {3, 5}
      writes D/<config>.csv in our tracks format (t,track_id,x,y,v,psi: every track the tracker
      holds after each scan) and its wall time per scan (each `next(tracker)`, which is the whole
      association/update/initiation/deletion step) to the JSON summary.

  gospa --tracks F --truth G [--c-m 5] [--p 1]
      Stone Soup's own GOSPAMetric (alpha = 2, no switching penalty) over the same files: prints
      a JSON object with the mean over timestamps of distance, localisation, missed and false.

  table --summary F
      Prints the comparison table from the summary JSON written by stonesoup.sh.

Only numpy, scipy and stonesoup (PyPI stonesoup==1.9.1) are needed.
"""

import argparse
import csv
import datetime
import json
import math
import os
import statistics
import sys
import time

import numpy as np

START = datetime.datetime(2025, 1, 1)


def stamp(t_s):
    return START + datetime.timedelta(seconds=t_s)


def read_scans(path, columns):
    """Rows of a CSV grouped by t (file order), as (t, [row dict...]); NaN/empty skipped."""
    scans = []
    with open(path, newline="") as f:
        rows = (line for line in f if line.strip() and not line.startswith("#"))
        reader = csv.DictReader(rows)
        for row in reader:
            row = {k.strip(): (v.strip() if v is not None else "") for k, v in row.items()}
            t = float(row["t"])
            if not scans or scans[-1][0] != t:
                scans.append((t, []))
            vals = {}
            bad = False
            for c in columns:
                text = row.get(c, "")
                v = float(text) if text != "" else math.nan
                if math.isnan(v):
                    bad = True
                vals[c] = v
            if not bad:
                scans[-1][1].append(vals)
    return scans


# ----------------------------------------------------------------------------------------------
# track


def make_tracker(scans, meas_sigma_m, q, gate_chi2, min_points, delete_steps):
    from stonesoup.base import Property
    from stonesoup.buffered_generator import BufferedGenerator
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.deleter.time import UpdateTimeStepsDeleter
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.initiator.simple import MultiMeasurementInitiator
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.measurement.linear import LinearGaussian
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel, ConstantVelocity)
    from stonesoup.predictor.kalman import KalmanPredictor
    from stonesoup.reader.base import DetectionReader
    from stonesoup.tracker.simple import MultiTargetTracker
    from stonesoup.types.detection import Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.updater.kalman import KalmanUpdater

    measurement_model = LinearGaussian(
        ndim_state=4, mapping=(0, 2), noise_covar=np.diag([meas_sigma_m ** 2] * 2))

    class CsvDetections(DetectionReader):
        """The scans of a detections CSV, already read."""
        scans: list = Property(doc="(t_s, [(x, y), ...]) per scan")

        @BufferedGenerator.generator_method
        def detections_gen(self):
            for t_s, rows in self.scans:
                ts = stamp(t_s)
                yield ts, {Detection(np.array([[r["x_meas"]], [r["y_meas"]]]), timestamp=ts,
                                     measurement_model=measurement_model) for r in rows}

    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(q), ConstantVelocity(q)])
    predictor = KalmanPredictor(transition)
    updater = KalmanUpdater(measurement_model)
    hypothesiser = DistanceHypothesiser(predictor, updater, measure=Mahalanobis(),
                                        missed_distance=math.sqrt(gate_chi2))
    associator = GNNWith2DAssignment(hypothesiser)
    # Prior for a new track: position from the detection, velocity unknown (road vehicles up to
    # about 35 m/s: 15 m/s per axis, one sigma).
    prior = GaussianState(np.zeros((4, 1)), np.diag([0.0, 15.0 ** 2, 0.0, 15.0 ** 2]))
    initiator = MultiMeasurementInitiator(
        prior_state=prior, measurement_model=measurement_model,
        deleter=UpdateTimeStepsDeleter(time_steps_since_update=2),
        data_associator=GNNWith2DAssignment(hypothesiser), updater=updater,
        min_points=min_points)
    deleter = UpdateTimeStepsDeleter(time_steps_since_update=delete_steps)
    return MultiTargetTracker(initiator=initiator, deleter=deleter,
                              detector=CsvDetections(scans), data_associator=associator,
                              updater=updater)


CHI2_2DOF = {"99": 9.210340371976184, "99.9": 13.815510557964274}


def grid(kind):
    if kind == "single":
        return [(2.0, "99.9", 3, 5)]
    return [(q, g, m, d) for q in (0.5, 2.0, 8.0) for g in ("99", "99.9") for m in (2, 3)
            for d in (3, 5)]


def config_name(q, g, m, d):
    return f"q{q:g}_gate{g}_min{m}_del{d}"


def run_track(args):
    scans = read_scans(args.detections, ["x_meas", "y_meas"])
    os.makedirs(args.out_dir, exist_ok=True)
    results = []
    k, n = (int(v) for v in args.shard.split("/"))
    for i, (q, g, m, d) in enumerate(grid(args.grid)):
        if i % n != k:
            continue
        name = config_name(q, g, m, d)
        tracker = make_tracker(scans, args.meas_sigma_m, q, CHI2_2DOF[g], m, d)
        ids = {}
        times = []
        out_path = os.path.join(args.out_dir, name + ".csv")
        with open(out_path + ".partial", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "track_id", "x", "y", "v", "psi"])
            it = iter(tracker)
            for t_s, _ in scans:
                t0 = time.perf_counter()
                _, tracks = next(it)
                times.append(time.perf_counter() - t0)
                rows = []
                for tr in tracks:
                    tid = ids.setdefault(id(tr), len(ids) + 1)
                    x = tr.state_vector
                    vx, vy = float(x[1, 0]), float(x[3, 0])
                    rows.append((tid, float(x[0, 0]), float(x[2, 0]), math.hypot(vx, vy),
                                 math.atan2(vy, vx)))
                for tid, px, py, v, psi in sorted(rows):
                    w.writerow([repr(t_s), tid, repr(px), repr(py), repr(v), repr(psi)])
        os.replace(out_path + ".partial", out_path)
        times.sort()
        p99 = times[min(len(times) - 1, max(0, math.ceil(0.99 * len(times)) - 1))]
        r = {"config": name, "q": q, "gate": g, "min_points": m, "delete_steps": d,
             "tracks_csv": out_path, "scans": len(times), "tracks_started": len(ids),
             "median_s_per_scan": statistics.median(times) if times else 0.0,
             "p99_s_per_scan": p99 if times else 0.0,
             "mean_s_per_scan": statistics.fmean(times) if times else 0.0}
        print(f"stonesoup {name}: {len(ids)} tracks, median {r['median_s_per_scan']*1e3:.2f} ms"
              f"/scan", file=sys.stderr, flush=True)
        results.append(r)
    if args.json:
        with open(args.json + ".partial", "w") as f:
            json.dump(results, f, indent=1)
        os.replace(args.json + ".partial", args.json)


# ----------------------------------------------------------------------------------------------
# gospa


def run_gospa(args):
    from stonesoup.metricgenerator.ospametric import GOSPAMetric
    from stonesoup.types.groundtruth import GroundTruthPath, GroundTruthState
    from stonesoup.types.state import State
    from stonesoup.types.track import Track

    def paths(path, id_col, cls_path, cls_state):
        by_id = {}
        for t_s, rows in read_scans(path, [id_col, "x", "y"]):
            ts = stamp(t_s)
            for r in rows:
                key = int(r[id_col])
                if key not in by_id:
                    by_id[key] = cls_path()
                by_id[key].append(cls_state(np.array([[r["x"]], [r["y"]]]), timestamp=ts))
        return list(by_id.values())

    tracks = paths(args.tracks, "track_id", Track, State)
    truths = paths(args.truth, "id", GroundTruthPath, GroundTruthState)
    gen = GOSPAMetric(c=args.c_m, p=args.p)
    meas, meas_ids = gen.extract_states(tracks, True)
    tru, tru_ids = gen.extract_states(truths, True)
    metric = gen.compute_over_time(meas, meas_ids, tru, tru_ids)
    values = metric.value if isinstance(metric.value, list) else [metric]
    n = len(values)
    mean = {k: sum(float(m.value[k]) for m in values) / n
            for k in ("distance", "localisation", "missed", "false")}
    print(json.dumps({"scans": n, "mean_gospa_m": mean["distance"],
                      "mean_localisation_m": mean["localisation"],
                      "mean_missed_m": mean["missed"], "mean_false_m": mean["false"],
                      "c_m": args.c_m, "p": args.p}))


# ----------------------------------------------------------------------------------------------
# table


def run_table(args):
    with open(args.summary) as f:
        s = json.load(f)
    print(f"machine: {s.get('machine', '?')}")
    for scene in s["scenes"]:
        print(f"\n{scene['name']}: {scene.get('description', '')}")
        hdr = (f"{'tracker':<34} {'GOSPA':>8} {'loc':>7} {'missed':>7} {'false':>7} "
               f"{'IDsw':>5} {'frag':>5} {'ms/scan med':>11} {'p99':>8} {'SS GOSPA':>9}")
        print(hdr)
        print("-" * len(hdr))
        for r in scene["rows"]:
            e = r["eval"]
            ss = r.get("stonesoup_gospa")
            ss_txt = f"{ss:9.4f}" if ss is not None else f"{'':>9}"
            print(f"{r['tracker']:<34} {e['mean_gospa_m']:8.4f} {e['mean_localisation_m']:7.3f} "
                  f"{e['mean_missed_m']:7.3f} {e['mean_false_m']:7.3f} {e['id_switches']:5d} "
                  f"{e['fragmentations']:5d} {r['median_s_per_scan']*1e3:11.4f} "
                  f"{r['p99_s_per_scan']*1e3:8.3f} {ss_txt}")
        for c in scene.get("checks", []):
            print(c)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("track", help="Stone Soup GNN over a detections CSV, a grid of configs")
    t.add_argument("--detections", required=True, help="detections CSV (t,x_meas,y_meas)")
    t.add_argument("--out-dir", required=True, help="directory for one tracks CSV per config")
    t.add_argument("--meas-sigma-m", type=float, required=True, help="per-axis noise sigma, m")
    t.add_argument("--grid", choices=["default", "single"], default="default",
                   help="the tuning grid (24 configs) or one config")
    t.add_argument("--json", help="write the per-config summary (timings) here")
    t.add_argument("--shard", default="0/1",
                   help="K/N: run only the configs whose grid index is K modulo N")
    g = sub.add_parser("gospa", help="Stone Soup's GOSPAMetric over a tracks and a truth CSV")
    g.add_argument("--tracks", required=True, help="tracks CSV (t,track_id,x,y,...)")
    g.add_argument("--truth", required=True, help="truth CSV (t,id,x,y,...)")
    g.add_argument("--c-m", type=float, default=5.0, help="cut-off c, m")
    g.add_argument("--p", type=float, default=1.0, help="order p")
    tb = sub.add_parser("table", help="print the comparison table of a summary JSON")
    tb.add_argument("--summary", required=True, help="summary JSON written by stonesoup.sh")
    args = ap.parse_args()
    {"track": run_track, "gospa": run_gospa, "table": run_table}[args.cmd](args)


if __name__ == "__main__":
    main()
