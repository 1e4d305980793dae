"""The Python package against `estimator track` on the shipped crossing scene: the same tracks,
bit for bit (track_csv: the same file; Tracker.step: the same values)."""

import numpy as np
import pytest

import ycoo_tracker
from conftest import CROSSING_RADAR, read_rows, read_scans, run_cli

SPREAD = ["var_x", "var_y", "cov_xy", "v_sigma", "psi_sigma"]
FIELDS = [("x", "x_m"), ("y", "y_m"), ("v", "v_mps"), ("psi", "psi_rad"),
          ("var_x", "var_x_m2"), ("var_y", "var_y_m2"), ("cov_xy", "cov_xy_m2"),
          ("v_sigma", "v_sigma_mps"), ("psi_sigma", "psi_sigma_rad")]


def cli_track(estimator_bin, det, out, algo, association, rate_hz=None):
    args = ["track", "--input", det, "--output", out, "--algo", algo,
            "--association", association,
            "--meas-sigma-m", CROSSING_RADAR["sigma_m"],
            "--p-detect", CROSSING_RADAR["p_detect"],
            "--clutter-per-scan", CROSSING_RADAR["clutter_per_scan"]]
    if rate_hz is not None:
        args += ["--rate-hz", rate_hz]
    return run_cli(estimator_bin, *args)


def same_bits(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both_nan = np.isnan(a) & np.isnan(b)
    return a.shape == b.shape and bool(np.all(both_nan | (a.view(np.uint64) == b.view(np.uint64))))


@pytest.mark.parametrize("association", ycoo_tracker.ASSOCIATIONS)
@pytest.mark.parametrize("algo", ycoo_tracker.ALGOS)
def test_track_csv_writes_the_cli_file_bit_for_bit(estimator_bin, crossing, tmp_path, algo,
                                                   association):
    det, _ = crossing
    ours, theirs = tmp_path / "py.csv", tmp_path / "cli.csv"
    summary = ycoo_tracker.track_csv(det, ours, algo=algo, association=association,
                                     **CROSSING_RADAR)
    cli = cli_track(estimator_bin, det, theirs, algo, association)
    assert ours.read_bytes() == theirs.read_bytes()
    assert summary["n_scans"] == 601
    assert summary["algo"] == algo and summary["association"] == association
    # The CLI's summary line carries the same counts.
    assert (f"{summary['n_scans']} scans, {summary['n_detections']} detections "
            f"({summary['nan_rows']} NaN rows skipped), {summary['tracks_started']} tracks "
            f"started, {summary['n_rows']} track rows") in cli.stderr
    assert summary["n_rows"] > 1000


def tracker_rows(tracker, scans):
    """{t: Tracks} of a Tracker stepped over the scans."""
    return {t: tracker.step(t, xy) for t, xy in scans}


def assert_same_tracks(cli_csv, ours, scans):
    rows = read_rows(cli_csv, "track_id")
    n_rows = 0
    for t, _ in scans:
        expected = rows.get(t, [])
        got = ours[t]
        assert len(got) == len(expected), f"t = {t}"
        assert got.t_s == t
        assert list(got.id) == [int(r["track_id"]) for r in expected], f"t = {t}"
        for col, attr in FIELDS:
            assert same_bits(getattr(got, attr), [r[col] for r in expected]), f"t = {t} {col}"
        n_rows += len(got)
    assert n_rows == sum(len(v) for v in rows.values())
    assert n_rows > 1000


def test_tracker_step_gives_the_cli_tracks_bit_for_bit(estimator_bin, crossing, tmp_path):
    det, _ = crossing
    cli = tmp_path / "cli.csv"
    cli_track(estimator_bin, det, cli, ycoo_tracker.DEFAULT_ALGO,
              ycoo_tracker.DEFAULT_ASSOCIATION, rate_hz=20)
    scans = read_scans(det)
    tracker = ycoo_tracker.Tracker(**CROSSING_RADAR, rate_hz=20.0)
    assert tracker.algo == ycoo_tracker.DEFAULT_ALGO
    assert tracker.association == ycoo_tracker.DEFAULT_ASSOCIATION
    assert tracker.period_s == 1 / 20.0
    assert_same_tracks(cli, tracker_rows(tracker, scans), scans)


def test_tracker_without_a_rate_matches_the_cli_without_one(estimator_bin, crossing, tmp_path):
    """The Tracker takes the period from its first two scans, the CLI the median of 64; on a
    scene at a fixed rate both give the same tracker."""
    det, _ = crossing
    cli = tmp_path / "cli.csv"
    cli_track(estimator_bin, det, cli, ycoo_tracker.DEFAULT_ALGO,
              ycoo_tracker.DEFAULT_ASSOCIATION)
    scans = read_scans(det)
    tracker = ycoo_tracker.Tracker(**CROSSING_RADAR)
    assert tracker.period_s is None
    first = tracker.step(*scans[0])
    assert len(first) == 0 and tracker.tracks_started == 0
    ours = {scans[0][0]: first}
    ours.update(tracker_rows(tracker, scans[1:]))
    assert tracker.period_s == pytest.approx(0.05, rel=1e-9)
    assert_same_tracks(cli, ours, scans)


def test_gospa_matches_track_eval(estimator_bin, crossing, tmp_path):
    """ycoo_tracker.gospa per scan, averaged, is `estimator track-eval`'s mean GOSPA."""
    import json
    det, truth = crossing
    cli = tmp_path / "cli.csv"
    cli_track(estimator_bin, det, cli, ycoo_tracker.DEFAULT_ALGO,
              ycoo_tracker.DEFAULT_ASSOCIATION)
    ev = json.loads(run_cli(estimator_bin, "track-eval", "--tracks", cli, "--truth", truth,
                            "--json").stdout)
    tracks, truths = read_rows(cli, "track_id"), read_rows(truth, "id")
    times = sorted(set(tracks) | set(truths))
    values = [ycoo_tracker.gospa(
        np.array([[r["x"], r["y"]] for r in tracks.get(t, [])]).reshape(-1, 2),
        np.array([[r["x"], r["y"]] for r in truths.get(t, [])]).reshape(-1, 2))["distance"]
        for t in times]
    assert ev["scans"] == len(times)
    assert np.mean(values) == pytest.approx(ev["mean_gospa_m"], rel=1e-9)
