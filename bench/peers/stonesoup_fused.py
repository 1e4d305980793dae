#!/usr/bin/env python3
"""bench/peers/stonesoup_fused.py: Stone Soup over several polar radars, the yardstick of
`estimator track --sensors`.

  stonesoup_fused.py --sensors SENSORS.toml --detections DET.csv --out-dir D
                     [--association gnn|jpda] [--grid single|small] [--json F] [--budget-s B]

Reads a sensors file (the project's `[[radar]]` tables, docs/multi-radar.md) and a polar
detections CSV (t,sensor,range_m,azimuth_rad,range_rate_mps; NaN rows = an empty scan), and
tracks every radar's scan in time order with one Stone Soup tracker, updated sequentially: each
detection carries its radar's `CartesianToBearingRangeRate` model (translation offset the pole,
rotation offset its yaw, noise diag(sigma_az^2, sigma_r^2, sigma_rr^2); Stone Soup's
`CartesianToBearingRangeRate2D`, whose conventions were checked to be the project's), the
updater is the `ExtendedKalmanUpdater`, the motion a constant-velocity
`CombinedLinearGaussianTransitionModel`, new tracks come from a `MultiMeasurementInitiator` and
end by an `UpdateTimeStepsDeleter`. The 2D range-rate model is not reversible, so the
initiator is given each detection converted to a position (`LinearGaussian`, the converted
covariance `J diag(sigma_r^2, sigma_az^2) J^T`); confirmed tracks take the polar detections.

  gnn:  GNNWith2DAssignment over a Mahalanobis DistanceHypothesiser (missed distance the square
        root of the 3-degree-of-freedom chi-square quantile of the gate), MultiTargetTracker.
  jpda: JPDA over a PDAHypothesiser (each radar's clutter density in its measurement space,
        clutter per scan over range x azimuth x range-rate span; P_D the radar's mean of
        p_detect and p_detect_at_range_max), MultiTargetMixtureTracker.

The grid (single: q 2, gate 99.9 %, 3 points, delete after 5 steps; small: q {0.5, 2} x delete
{5, 10}) is tuned on physics, the same for every scene. A step is one radar's scan; since a
radar sees only part of the area, the deleter's steps count every radar's scans. Tracks are
written after the last radar of each time, in the project's tracks format, one file per
configuration (D/<config>.csv); the JSON has the time per scan.

Needs numpy, scipy and stonesoup (PyPI stonesoup==1.9.1); Python 3.11 (tomllib).
"""

import argparse
import csv
import json
import math
import os
import signal
import statistics
import sys
import time
import tomllib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stonesoup_peer import Budget, _alarm, percentile_99, stamp  # noqa: E402

CLUTTER_RANGE_RATE_MAX_MPS = 40.0  # the project's clutter span (traffic::sensors)
CHI2_3DOF = {"99": 11.344866730144373, "99.9": 16.266236196238129}


def read_radars(path):
    with open(path, "rb") as f:
        raw = tomllib.load(f)["radar"]
    return {r["id"]: r for r in raw}


def read_scans(path):
    """[(t_s, sensor, [(range, az, rr), ...]), ...] in file order, one entry per radar scan."""
    scans = []
    with open(path, newline="") as f:
        rd = csv.DictReader(row for row in f if not row.startswith("#"))
        for row in rd:
            t_s, sensor = float(row["t"]), row["sensor"].strip()
            if not scans or scans[-1][0] != t_s or scans[-1][1] != sensor:
                scans.append((t_s, sensor, []))
            vals = [float(row[k]) for k in ("range_m", "azimuth_rad", "range_rate_mps")]
            if all(math.isfinite(v) for v in vals):
                scans[-1][2].append(vals)
    return scans


def models(radars):
    from stonesoup.models.measurement.nonlinear import CartesianToBearingRangeRate2D
    out = {}
    for rid, r in radars.items():
        noise = np.diag([math.radians(r["sigma_azimuth_deg"]) ** 2, r["sigma_range_m"] ** 2,
                         r["sigma_range_rate_mps"] ** 2])
        out[rid] = CartesianToBearingRangeRate2D(
            ndim_state=4, mapping=(0, 2), velocity_mapping=(1, 3), noise_covar=noise,
            translation_offset=np.array([[r["x_m"]], [r["y_m"]]]),
            rotation_offset=np.array([[0.0], [0.0], [math.radians(r["yaw_deg"])]]))
    return out


def make_tracker(scans, radars, cfg):
    from stonesoup.base import Property
    from stonesoup.buffered_generator import BufferedGenerator
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.dataassociator.probability import JPDA
    from stonesoup.deleter.time import UpdateTimeStepsDeleter
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.hypothesiser.probability import PDAHypothesiser
    from stonesoup.initiator.simple import MultiMeasurementInitiator
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel, ConstantVelocity)
    from stonesoup.predictor.kalman import ExtendedKalmanPredictor
    from stonesoup.reader.base import DetectionReader
    from stonesoup.tracker.simple import MultiTargetMixtureTracker, MultiTargetTracker
    from stonesoup.types.detection import Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.updater.kalman import ExtendedKalmanUpdater

    from stonesoup.initiator.base import Initiator
    from stonesoup.models.measurement.linear import LinearGaussian

    mm = models(radars)
    by_model = {id(m): radars[rid] for rid, m in mm.items()}

    def converted(det):
        """A polar detection as a position with its converted covariance."""
        r = by_model[id(det.measurement_model)]
        az, rng = float(det.state_vector[0, 0]), float(det.state_vector[1, 0])
        a = math.radians(r["yaw_deg"]) + az
        c, s_ = math.cos(a), math.sin(a)
        jac = np.array([[c, -rng * s_], [s_, rng * c]])
        cov = jac @ np.diag([r["sigma_range_m"] ** 2,
                             math.radians(r["sigma_azimuth_deg"]) ** 2]) @ jac.T
        pos = np.array([[r["x_m"] + rng * c], [r["y_m"] + rng * s_]])
        return Detection(pos, timestamp=det.timestamp, measurement_model=LinearGaussian(
            ndim_state=4, mapping=(0, 2), noise_covar=cov))

    class ConvertingInitiator(Initiator):
        inner: Initiator = Property(doc="the initiator of converted detections")

        def initiate(self, detections, timestamp, **kwargs):
            return self.inner.initiate({converted(d) for d in detections}, timestamp, **kwargs)

    class PolarDetections(DetectionReader):
        scans: list = Property(doc="(t_s, sensor, [(r, az, rr), ...]) per radar scan")

        @BufferedGenerator.generator_method
        def detections_gen(self):
            for t_s, sensor, rows in self.scans:
                ts = stamp(t_s)
                model = mm[sensor]
                yield ts, {Detection(np.array([[az], [r], [rr]]), timestamp=ts,
                                     measurement_model=model) for r, az, rr in rows}

    q = cfg["q"]
    transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])
    predictor = ExtendedKalmanPredictor(transition)
    updater = ExtendedKalmanUpdater(measurement_model=None)
    distance = DistanceHypothesiser(predictor, updater, measure=Mahalanobis(),
                                    missed_distance=math.sqrt(CHI2_3DOF[cfg["gate"]]))
    prior = GaussianState(np.zeros((4, 1)), np.diag([0.0, 15.0 ** 2, 0.0, 15.0 ** 2]))
    initiator = ConvertingInitiator(MultiMeasurementInitiator(
        prior_state=prior, measurement_model=None,
        deleter=UpdateTimeStepsDeleter(time_steps_since_update=2 * len(radars)),
        data_associator=GNNWith2DAssignment(DistanceHypothesiser(
            predictor, updater, measure=Mahalanobis(), missed_distance=math.sqrt(13.8155))),
        updater=updater, min_points=cfg["min_points"]))
    deleter = UpdateTimeStepsDeleter(time_steps_since_update=cfg["delete_steps"])
    detector = PolarDetections(scans)
    if cfg["association"] == "gnn":
        return MultiTargetTracker(initiator=initiator, deleter=deleter, detector=detector,
                                  data_associator=GNNWith2DAssignment(distance), updater=updater)
    # One clutter density and P_D for all radars (Stone Soup's hypothesiser takes one): the mean.
    dens = statistics.fmean(
        r.get("clutter_per_scan", 0.0) / (r["range_max_m"] * 2 * math.radians(r["azimuth_deg"])
                                          * 2 * CLUTTER_RANGE_RATE_MAX_MPS) for r in radars.values())
    pd = statistics.fmean(0.5 * (r["p_detect"] + r.get("p_detect_at_range_max", r["p_detect"]))
                          for r in radars.values())
    hyp = PDAHypothesiser(predictor=predictor, updater=updater,
                          clutter_spatial_density=max(dens, 1e-12), prob_detect=pd,
                          prob_gate=0.999 if cfg["gate"] == "99.9" else 0.99)
    return MultiTargetMixtureTracker(initiator=initiator, deleter=deleter, detector=detector,
                                     data_associator=JPDA(hypothesiser=hyp), updater=updater)


def grid(association, kind, n_radars):
    if kind == "single":
        points = [(2.0, 3, 5 * n_radars)]
    else:
        points = [(q, 3, d * n_radars) for q in (0.5, 2.0) for d in (5, 10)]
    gate = "99.9"
    return [{"association": association, "q": q, "gate": gate, "min_points": m,
             "delete_steps": d, "config": f"{association}_q{q:g}_min{m}_del{d}"}
            for q, m, d in points]


def run(args):
    radars = read_radars(args.sensors)
    scans = read_scans(args.detections)
    unknown = {s for _, s, _ in scans} - set(radars)
    if unknown:
        sys.exit(f"{args.detections}: radars {sorted(unknown)} are not in {args.sensors}")
    os.makedirs(args.out_dir, exist_ok=True)
    signal.signal(signal.SIGALRM, _alarm)
    results = []
    for cfg in grid(args.association, args.grid, len(radars)):
        tracker = make_tracker(scans, radars, cfg)
        out_path = os.path.join(args.out_dir, cfg["config"] + ".csv")
        ids, times, finished = {}, [], True
        wall0 = time.perf_counter()
        if args.budget_s > 0:
            signal.setitimer(signal.ITIMER_REAL, args.budget_s)
        try:
            with open(out_path + ".partial", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["t", "track_id", "x", "y", "v", "psi"])
                it = iter(tracker)
                for i, (t_s, _, _) in enumerate(scans):
                    t0 = time.perf_counter()
                    _, tracks = next(it)
                    times.append(time.perf_counter() - t0)
                    if i + 1 < len(scans) and scans[i + 1][0] == t_s:
                        continue  # the next radar scans at the same time: write after it
                    rows = []
                    for tr in tracks:
                        tid = ids.setdefault(id(tr), len(ids) + 1)
                        x = tr.state_vector
                        vx, vy = float(x[1, 0]), float(x[3, 0])
                        rows.append((tid, float(x[0, 0]), float(x[2, 0]), math.hypot(vx, vy),
                                     math.atan2(vy, vx)))
                    for tid, px, py, v, psi in sorted(rows):
                        w.writerow([repr(t_s), tid, repr(px), repr(py), repr(v), repr(psi)])
            signal.setitimer(signal.ITIMER_REAL, 0)
            os.replace(out_path + ".partial", out_path)
        except Budget:
            finished = False
            os.remove(out_path + ".partial")
        times.sort()
        r = dict(cfg)
        r.update({"tracks_csv": out_path if finished else None, "finished": finished,
                  "scans": len(times), "scans_total": len(scans), "tracks_started": len(ids),
                  "wall_s": time.perf_counter() - wall0,
                  "median_s_per_scan": statistics.median(times) if times else 0.0,
                  "p99_s_per_scan": percentile_99(times)})
        print(f"stonesoup fused {cfg['config']}: {len(ids)} tracks, median "
              f"{r['median_s_per_scan'] * 1e3:.2f} ms/scan, p99 {r['p99_s_per_scan'] * 1e3:.2f} ms,"
              f" {r['wall_s']:.1f} s{'' if finished else ' (stopped by --budget-s)'}",
              file=sys.stderr, flush=True)
        results.append(r)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(results, f, indent=1)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sensors", required=True)
    p.add_argument("--detections", required=True)
    p.add_argument("--out-dir", required=True)
    p.add_argument("--association", choices=["gnn", "jpda"], default="gnn")
    p.add_argument("--grid", choices=["single", "small"], default="single")
    p.add_argument("--json")
    p.add_argument("--budget-s", type=float, default=0.0)
    run(p.parse_args())


if __name__ == "__main__":
    main()
