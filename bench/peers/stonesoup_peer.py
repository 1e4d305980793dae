#!/usr/bin/env python3
"""bench/peers/stonesoup_peer.py: the Stone Soup yardstick for `estimator track`.

Subcommands (bench/peers/stonesoup.sh drives them):

  track --association gnn|jpda --detections F --out-dir D --meas-sigma-m S
        [--p-detect P --clutter-density L] [--grid default|single] [--json F] [--shard K/N]
        [--budget-s B]
      A Stone Soup multi-target tracker over a detections CSV (t,x_meas,y_meas; our format, NaN
      rows = no detection). Both associations share a constant-velocity Kalman filter
      (CombinedLinearGaussianTransitionModel of two ConstantVelocity), LinearGaussian position
      measurements, a MultiMeasurementInitiator (tentative tracks held until `min_points`
      updates; its own GNNWith2DAssignment over a Mahalanobis DistanceHypothesiser) and an
      UpdateTimeStepsDeleter.
        gnn:  GNNWith2DAssignment over a DistanceHypothesiser (Mahalanobis, missed_distance =
              sqrt(chi2 quantile, 2 dof)), run by stonesoup.tracker.simple.MultiTargetTracker.
              Grid: q {0.5, 2, 8} x gate {99 %, 99.9 %} x min_points {2, 3} x deleter {3, 5}
              (24 configurations); single: q 2, gate 99.9 %, min 3, del 5.
        jpda: stonesoup.dataassociator.probability.JPDA over a PDAHypothesiser
              (clutter_spatial_density = --clutter-density, clutter per scan / FOV area in
              1/m^2; prob_detect = --p-detect; prob_gate 0.99), run by
              stonesoup.tracker.simple.MultiTargetMixtureTracker; a track's output state is its
              mixture-reduced mean (Track.state after the tracker's gm_reduce_single). The
              initiator's gate is chi2 99 %. Grid: q {0.5, 2, 8} x min_points {2, 3} x deleter
              {3, 5} (12 configurations); single: q 2, min 3, del 5.
        small (either association): q {0.5, 2} x min_points 3 x deleter {3, 5} at the gate above
              (4 configurations), for scenes too long for the full grid.
      q is ConstantVelocity's noise_diff_coeff (m^2/s^3); the deleter drops a track after
      time_steps_since_update scans without an update. Every configuration writes D/<config>.csv
      in our tracks format (t,track_id,x,y,v,psi: every track the tracker holds after each scan)
      and its wall time per scan (each `next(tracker)`: the whole association/update/
      initiation/deletion step) to the JSON summary. With --budget-s B a configuration that has
      not finished after B seconds is stopped (SIGALRM) and recorded with "finished": false and
      no tracks CSV (Stone Soup's JPDA enumerates every joint hypothesis of all tracks, so its
      cost grows exponentially with the number of tracks that have a detection in their gate).

  gospa --tracks F --truth G [--c-m 5] [--p 1]
      Stone Soup's own GOSPAMetric (alpha = 2, no switching penalty) over the same files: prints
      a JSON object with the mean over timestamps of distance, localisation, missed and false.

  summarize --out-dir D --scenes A,B --ours N1,N2 [--python P] [--date T] [--grid G]
            [--load-before L] [--load-after L]
      Writes D/summary.json from the files stonesoup.sh leaves under D/<scene>/: ours, the best
      configuration of each association (lowest mean GOSPA of `estimator track-eval`), Stone
      Soup's GOSPAMetric cross-check, the ratios of the first of ours to the better Stone Soup
      association, the grids.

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
import signal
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


def make_tracker(scans, meas_sigma_m, cfg, p_detect=None, clutter_density=None):
    """The Stone Soup tracker of one configuration (module docs)."""
    from stonesoup.base import Property
    from stonesoup.buffered_generator import BufferedGenerator
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.dataassociator.probability import JPDA
    from stonesoup.deleter.time import UpdateTimeStepsDeleter
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.hypothesiser.probability import PDAHypothesiser
    from stonesoup.initiator.simple import MultiMeasurementInitiator
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.measurement.linear import LinearGaussian
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel, ConstantVelocity)
    from stonesoup.predictor.kalman import KalmanPredictor
    from stonesoup.reader.base import DetectionReader
    from stonesoup.tracker.simple import MultiTargetMixtureTracker, MultiTargetTracker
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

    q = cfg["q"]
    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(q), ConstantVelocity(q)])
    predictor = KalmanPredictor(transition)
    updater = KalmanUpdater(measurement_model)
    gate_chi2 = CHI2_2DOF[cfg["gate"]]
    distance = DistanceHypothesiser(predictor, updater, measure=Mahalanobis(),
                                    missed_distance=math.sqrt(gate_chi2))
    # Prior for a new track: position from the detection, velocity unknown (road vehicles up to
    # about 35 m/s: 15 m/s per axis, one sigma).
    prior = GaussianState(np.zeros((4, 1)), np.diag([0.0, 15.0 ** 2, 0.0, 15.0 ** 2]))
    initiator = MultiMeasurementInitiator(
        prior_state=prior, measurement_model=measurement_model,
        deleter=UpdateTimeStepsDeleter(time_steps_since_update=2),
        data_associator=GNNWith2DAssignment(distance), updater=updater,
        min_points=cfg["min_points"])
    deleter = UpdateTimeStepsDeleter(time_steps_since_update=cfg["delete_steps"])
    if cfg["association"] == "gnn":
        return MultiTargetTracker(initiator=initiator, deleter=deleter,
                                  detector=CsvDetections(scans),
                                  data_associator=GNNWith2DAssignment(distance),
                                  updater=updater)
    hypothesiser = PDAHypothesiser(predictor=predictor, updater=updater,
                                   clutter_spatial_density=clutter_density,
                                   prob_detect=p_detect, prob_gate=GATE_PROB[cfg["gate"]])
    return MultiTargetMixtureTracker(initiator=initiator, deleter=deleter,
                                     detector=CsvDetections(scans),
                                     data_associator=JPDA(hypothesiser=hypothesiser),
                                     updater=updater)


CHI2_2DOF = {"99": 9.210340371976184, "99.9": 13.815510557964274}
GATE_PROB = {"99": 0.99, "99.9": 0.999}


def grid(association, kind):
    """The configurations of one association's grid (module docs), as dicts."""
    if kind == "small":
        gate = "99.9" if association == "gnn" else "99"
        points = [(q, gate, 3, d) for q in (0.5, 2.0) for d in (3, 5)]
    elif association == "gnn":
        points = [(2.0, "99.9", 3, 5)] if kind == "single" else [
            (q, g, m, d) for q in (0.5, 2.0, 8.0) for g in ("99", "99.9") for m in (2, 3)
            for d in (3, 5)]
    else:
        points = [(2.0, "99", 3, 5)] if kind == "single" else [
            (q, "99", m, d) for q in (0.5, 2.0, 8.0) for m in (2, 3) for d in (3, 5)]
    return [{"association": association, "q": q, "gate": g, "min_points": m, "delete_steps": d,
             "config": f"{association}_q{q:g}_gate{g}_min{m}_del{d}"}
            for q, g, m, d in points]


class Budget(Exception):
    """A configuration ran out of its --budget-s."""


def _alarm(signum, frame):
    raise Budget()


def percentile_99(sorted_times):
    n = len(sorted_times)
    return sorted_times[min(n - 1, max(0, math.ceil(0.99 * n) - 1))] if n else 0.0


def run_track(args):
    scans = read_scans(args.detections, ["x_meas", "y_meas"])
    os.makedirs(args.out_dir, exist_ok=True)
    results = []
    k, n = (int(v) for v in args.shard.split("/"))
    signal.signal(signal.SIGALRM, _alarm)
    for i, cfg in enumerate(grid(args.association, args.grid)):
        if i % n != k:
            continue
        name = cfg["config"]
        tracker = make_tracker(scans, args.meas_sigma_m, cfg, args.p_detect,
                               args.clutter_density)
        ids = {}
        times = []
        finished = True
        out_path = os.path.join(args.out_dir, name + ".csv")
        wall0 = time.perf_counter()
        if args.budget_s > 0:
            signal.setitimer(signal.ITIMER_REAL, args.budget_s)
        try:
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
                        # Track.state_vector: the last state's mean (for JPDA the reduced
                        # mixture).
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
        wall = time.perf_counter() - wall0
        times.sort()
        r = dict(cfg)
        r.update({"tracks_csv": out_path if finished else None, "finished": finished,
                  "scans": len(times), "scans_total": len(scans), "tracks_started": len(ids),
                  "wall_s": wall,
                  "median_s_per_scan": statistics.median(times) if times else 0.0,
                  "p99_s_per_scan": percentile_99(times),
                  "mean_s_per_scan": statistics.fmean(times) if times else 0.0})
        state = "" if finished else f" (stopped by --budget-s {args.budget_s:g} after " \
                                    f"{len(times)}/{len(scans)} scans)"
        print(f"stonesoup {name}: {len(ids)} tracks, median {r['median_s_per_scan']*1e3:.2f} ms"
              f"/scan, p99 {r['p99_s_per_scan']*1e3:.2f} ms, {wall:.1f} s{state}",
              file=sys.stderr, flush=True)
        results.append(r)
        if args.json:
            with open(args.json + ".partial", "w") as f:
                json.dump(results, f, indent=1)
            os.replace(args.json + ".partial", args.json)
    if args.json and not results:
        with open(args.json, "w") as f:
            json.dump(results, f)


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
# summarize


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            return next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        return "?"


def run_summarize(args):
    """summary.json from the files stonesoup.sh leaves under --out-dir (one folder per scene)."""
    import glob
    import re
    import subprocess

    out = args.out_dir
    summary = {"date": args.date, "grid": args.grid,
               "machine": f"{cpu_model()}, {os.cpu_count()} CPUs, load average "
                          f"{args.load_before} before / {args.load_after} after",
               "scenes": []}
    for scene in args.scenes.split(","):
        d = os.path.join(out, scene)
        with open(os.path.join(d, "radar.txt")) as f:
            sigma, pd, clutter, fov, fov_source, density = f.read().splitlines()[:6]
        b = [float(v) for v in fov.split(",")]
        radar = {"sigma_m": float(sigma), "p_detect": float(pd),
                 "clutter_per_scan": float(clutter), "fov": fov,
                 "fov_area_m2": (b[1] - b[0]) * (b[3] - b[2]), "fov_source": fov_source,
                 "clutter_density_per_m2": float(density)}
        rows, checks = [], []
        for name in args.ours.split(","):
            with open(os.path.join(d, "ours", name + ".stderr")) as f:
                err = f.read()
            with open(os.path.join(d, "ours", name + ".flags")) as f:
                flags = f.read().strip()
            m = re.search(r"median ([0-9.]+) us, p99 ([0-9.]+) us", err)
            with open(os.path.join(d, "ours", name + ".eval.json")) as f:
                ev = json.load(f)
            rows.append({"tracker": f"ours {name}", "kind": "ours", "flags": flags,
                         "tracks_csv": os.path.join(d, "ours", name + ".csv"), "eval": ev,
                         "median_s_per_scan": float(m.group(1)) * 1e-6,
                         "p99_s_per_scan": float(m.group(2)) * 1e-6})
        grids, best = {}, {}
        for assoc in ("gnn", "jpda"):
            configs = []
            for f in sorted(glob.glob(os.path.join(d, "stonesoup", assoc + "-shard*.json"))):
                with open(f) as fh:
                    configs += json.load(fh)
            for c in configs:
                c["eval"] = None
                if c.get("finished", True) and c.get("tracks_csv"):
                    with open(c["tracks_csv"][:-4] + ".eval.json") as fh:
                        c["eval"] = json.load(fh)
            done = sorted((c for c in configs if c["eval"]), key=lambda c: c["eval"]["mean_gospa_m"])
            grids[assoc] = [{"config": c["config"],
                             "mean_gospa_m": c["eval"]["mean_gospa_m"] if c["eval"] else None,
                             "id_switches": c["eval"]["id_switches"] if c["eval"] else None,
                             "median_s_per_scan": c["median_s_per_scan"],
                             "p99_s_per_scan": c["p99_s_per_scan"], "wall_s": c["wall_s"],
                             "scans": c["scans"], "finished": c["eval"] is not None}
                            for c in done + [c for c in configs if not c["eval"]]]
            label = {"gnn": "GNN", "jpda": "JPDA"}[assoc]
            if done:
                c = done[0]
                best[assoc] = {"tracker": f"stonesoup {label} best {c['config'][len(assoc) + 1:]}",
                               "kind": "stonesoup", "association": assoc, "config": c["config"],
                               "tracks_csv": c["tracks_csv"], "eval": c["eval"],
                               "median_s_per_scan": c["median_s_per_scan"],
                               "p99_s_per_scan": c["p99_s_per_scan"]}
                rows.append(best[assoc])
            else:
                rows.append({"tracker": f"stonesoup {label}", "kind": "stonesoup",
                             "association": assoc, "eval": None,
                             "note": f"no configuration finished ({len(configs)} stopped by the "
                                     f"time budget)" if configs else "not run"})
        truth = os.path.join(d, "truth.csv")
        for r in rows:
            if r.get("eval") is None:
                continue
            ss = json.loads(subprocess.run(
                [args.python, os.path.abspath(__file__), "gospa", "--tracks", r["tracks_csv"],
                 "--truth", truth], check=True, capture_output=True, text=True).stdout)
            r["stonesoup_gospa"] = ss["mean_gospa_m"]
            ours = r["eval"]["mean_gospa_m"]
            rel = abs(ss["mean_gospa_m"] - ours) / max(abs(ours), 1e-12)
            checks.append(f"  GOSPA cross-check {r['tracker']}: track-eval {ours:.9f} vs Stone "
                          f"Soup GOSPAMetric {ss['mean_gospa_m']:.9f} (relative difference "
                          f"{rel:.1e}; scans {r['eval']['scans']} vs {ss['scans']})")
        ratios = {}
        if best:
            ref = rows[0]
            ss_best = min(best.values(), key=lambda r: r["eval"]["mean_gospa_m"])
            ratios = {"ours": ref["tracker"], "stonesoup": ss_best["tracker"],
                      "gospa_ratio": ref["eval"]["mean_gospa_m"] / ss_best["eval"]["mean_gospa_m"],
                      "median_time_ratio": ss_best["median_s_per_scan"]
                      / max(ref["median_s_per_scan"], 1e-12),
                      "p99_time_ratio": ss_best["p99_s_per_scan"]
                      / max(ref["p99_s_per_scan"], 1e-12)}
            checks.append(f"  {ref['tracker']} vs the better Stone Soup association "
                          f"({ss_best['tracker']}): GOSPA ratio {ratios['gospa_ratio']:.3f} "
                          f"(ours / Stone Soup); Stone Soup takes "
                          f"{ratios['median_time_ratio']:.0f}x the time per scan (median), "
                          f"{ratios['p99_time_ratio']:.0f}x (p99)")
            for r in rows:
                if r["kind"] != "ours":
                    continue
                for b2 in best.values():
                    checks.append(f"  {r['tracker']}: {b2['median_s_per_scan'] / max(r['median_s_per_scan'], 1e-12):.0f}x "
                                  f"less time per scan (median) than {b2['tracker']}")
        with open(os.path.join(d, "export.txt")) as f:
            desc = f.read().strip()
        summary["scenes"].append({"name": scene, "description": desc, "radar": radar,
                                  "rows": rows, "ratios": ratios, "checks": checks,
                                  "stonesoup_grid": grids})
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)


# ----------------------------------------------------------------------------------------------
# table


def run_table(args):
    with open(args.summary) as f:
        s = json.load(f)
    print(f"date: {s.get('date', '?')}")
    print(f"machine: {s.get('machine', '?')}")
    print(f"Stone Soup grid: {s.get('grid', '?')}")
    for scene in s["scenes"]:
        print(f"\n{scene['name']}: {scene.get('description', '')}")
        radar = scene.get("radar", {})
        if radar:
            print(f"  Stone Soup JPDA: prob_detect {radar['p_detect']:g}, clutter_spatial_density "
                  f"{radar['clutter_density_per_m2']:.6g} /m^2 ({radar['clutter_per_scan']:g} "
                  f"clutter/scan over FOV {radar['fov']} = {radar['fov_area_m2']:g} m^2, "
                  f"{radar['fov_source']})")
        hdr = (f"{'tracker':<42} {'GOSPA':>8} {'loc':>7} {'missed':>7} {'false':>7} "
               f"{'IDsw':>5} {'frag':>5} {'ms/scan med':>11} {'p99':>8} {'SS GOSPA':>9}")
        print(hdr)
        print("-" * len(hdr))
        for r in scene["rows"]:
            e = r.get("eval")
            if e is None:
                print(f"{r['tracker']:<42} {r.get('note', 'no result')}")
                continue
            ss = r.get("stonesoup_gospa")
            ss_txt = f"{ss:9.4f}" if ss is not None else f"{'':>9}"
            print(f"{r['tracker']:<42} {e['mean_gospa_m']:8.4f} {e['mean_localisation_m']:7.3f} "
                  f"{e['mean_missed_m']:7.3f} {e['mean_false_m']:7.3f} {e['id_switches']:5d} "
                  f"{e['fragmentations']:5d} {r['median_s_per_scan']*1e3:11.4f} "
                  f"{r['p99_s_per_scan']*1e3:8.3f} {ss_txt}")
        for r in scene["rows"]:
            if r.get("flags") is not None:
                print(f"  {r['tracker']}: estimator track {r['flags'] or '(no algorithm or association flags)'}")
        for c in scene.get("checks", []):
            print(c)
        for assoc, configs in scene.get("stonesoup_grid", {}).items():
            print(f"  Stone Soup {assoc} grid ({len(configs)} configurations, by mean GOSPA):")
            for c in configs:
                if c.get("mean_gospa_m") is None:
                    print(f"    {c['config']:<30} {'':>8} stopped after {c['scans']} scans "
                          f"({c['median_s_per_scan']*1e3:.1f} ms/scan median)")
                    continue
                print(f"    {c['config']:<30} GOSPA {c['mean_gospa_m']:8.4f}  IDsw "
                      f"{c['id_switches']:4d}  {c['median_s_per_scan']*1e3:8.2f} ms/scan median  "
                      f"{c['wall_s']:7.1f} s")


def positive(text):
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"'{text}' must be a finite number > 0")
    return v


def probability(text):
    v = float(text)
    if not (0 < v < 1):
        raise argparse.ArgumentTypeError(f"'{text}' must be in (0, 1)")
    return v


def shard(text):
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not K/N") from None
    if not (n >= 1 and 0 <= k < n):
        raise argparse.ArgumentTypeError(f"'{text}': need 0 <= K < N")
    return text


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("track", help="Stone Soup GNN or JPDA over a detections CSV, a grid")
    t.add_argument("--association", choices=["gnn", "jpda"], required=True,
                   help="GNNWith2DAssignment or JPDA (module docs)")
    t.add_argument("--detections", required=True, help="detections CSV (t,x_meas,y_meas)")
    t.add_argument("--out-dir", required=True, help="directory for one tracks CSV per config")
    t.add_argument("--meas-sigma-m", type=positive, required=True,
                   help="per-axis noise sigma, m")
    t.add_argument("--p-detect", type=probability,
                   help="jpda: PDAHypothesiser prob_detect (the scene's P_D)")
    t.add_argument("--clutter-density", type=positive,
                   help="jpda: PDAHypothesiser clutter_spatial_density, 1/m^2 per scan")
    t.add_argument("--grid", choices=["default", "small", "single"], default="default",
                   help="the tuning grid (gnn 24, jpda 12 configs) or one config")
    t.add_argument("--json", help="write the per-config summary (timings) here")
    t.add_argument("--shard", default="0/1", type=shard,
                   help="K/N: run only the configs whose grid index is K modulo N")
    t.add_argument("--budget-s", type=float, default=0.0,
                   help="stop a configuration after this many seconds (0: no limit)")
    g = sub.add_parser("gospa", help="Stone Soup's GOSPAMetric over a tracks and a truth CSV")
    g.add_argument("--tracks", required=True, help="tracks CSV (t,track_id,x,y,...)")
    g.add_argument("--truth", required=True, help="truth CSV (t,id,x,y,...)")
    g.add_argument("--c-m", type=float, default=5.0, help="cut-off c, m")
    g.add_argument("--p", type=float, default=1.0, help="order p")
    sm = sub.add_parser("summarize", help="summary.json from stonesoup.sh's output folder")
    sm.add_argument("--out-dir", required=True, help="target/peers/stonesoup")
    sm.add_argument("--scenes", required=True, help="comma-separated scene folders")
    sm.add_argument("--ours", required=True, help="comma-separated names of our configurations")
    sm.add_argument("--python", default=sys.executable, help="the venv's python (for gospa)")
    sm.add_argument("--date", default="?", help="when the run started")
    sm.add_argument("--grid", default="?", help="the grids, as text")
    sm.add_argument("--load-before", default="?", help="load average before the run")
    sm.add_argument("--load-after", default="?", help="load average after the run")
    tb = sub.add_parser("table", help="print the comparison table of a summary JSON")
    tb.add_argument("--summary", required=True, help="summary JSON written by stonesoup.sh")
    args = ap.parse_args()
    if args.cmd == "track" and args.association == "jpda" and (
            args.p_detect is None or args.clutter_density is None):
        t.error("--association jpda needs --p-detect and --clutter-density")
    {"track": run_track, "gospa": run_gospa, "summarize": run_summarize,
     "table": run_table}[args.cmd](args)


if __name__ == "__main__":
    main()
