"""Bad input raises a clear exception naming the argument, with the command line's text where
the command line has one, and leaves the tracker usable; nothing crashes the interpreter."""

import subprocess
import sys

import numpy as np
import pytest

import ycoo_tracker
from conftest import CROSSING_RADAR, run_cli

RADAR = {"sigma_m": 0.5, "p_detect": 0.9, "clutter_per_scan": 1.0}
GOOD = np.array([[0.0, 0.0], [10.0, 5.0]])


def same_tracks(a, b):
    """Two scans' tracks are the same: ids and positions."""
    return (list(a.id) == list(b.id) and np.array_equal(a.x_m, b.x_m)
            and np.array_equal(a.y_m, b.y_m))


def cli_error(estimator_bin, *args):
    """The CLI's error line (exit code 2) without the program prefix."""
    r = run_cli(estimator_bin, *args, check=False)
    assert r.returncode == 2, r.stderr
    line = next(l for l in r.stderr.splitlines() if l.startswith("estimator: error: "))
    return line[len("estimator: error: "):]


@pytest.mark.parametrize("bad", [
    np.zeros((3, 3)), np.zeros(4), np.zeros((2, 2, 2)), [[1.0, 2.0, 3.0]],
])
def test_wrong_shapes_are_refused(bad):
    tracker = ycoo_tracker.Tracker(**RADAR, rate_hz=10)
    with pytest.raises(ValueError, match=r"^detections: expected an \(n, 2\) array"):
        tracker.step(0.0, bad)
    # The refused call left nothing behind: the next scan is tracked as by a fresh tracker.
    assert same_tracks(tracker.step(0.0, GOOD),
                       ycoo_tracker.Tracker(**RADAR, rate_hz=10).step(0.0, GOOD))


def test_non_numeric_detections_are_a_type_error():
    tracker = ycoo_tracker.Tracker(**RADAR, rate_hz=10)
    with pytest.raises(TypeError, match="^detections: "):
        tracker.step(0.0, [["a", "b"]])
    with pytest.raises(TypeError, match="^detections: "):
        tracker.step(0.0, object())


def test_empty_and_list_input_are_accepted():
    tracker = ycoo_tracker.Tracker(**RADAR, rate_hz=10)
    assert len(tracker.step(0.0, np.empty((0, 2)))) == 0
    assert len(tracker.step(0.1, [])) == 0
    assert len(tracker.step(0.2, [[1, 2], [3, 4]])) == 0  # ints are converted
    assert len(tracker.step(0.3, np.asfortranarray(GOOD))) == 0


@pytest.mark.parametrize("x", [np.nan, np.inf, -np.inf])
def test_non_finite_detections_are_refused_and_the_tracker_goes_on(x):
    tracker = ycoo_tracker.Tracker(**RADAR, rate_hz=10)
    with pytest.raises(ValueError, match=r"^detections: row 1 is not finite"):
        tracker.step(0.0, np.array([[0.0, 0.0], [x, 1.0]]))
    tracker.step(0.0, GOOD)


@pytest.mark.parametrize("rate_hz", [10.0, None])
def test_time_going_back_or_nan_is_refused(rate_hz):
    tracker = ycoo_tracker.Tracker(**RADAR, rate_hz=rate_hz)
    tracker.step(1.0, GOOD)
    with pytest.raises(ValueError,
                       match=r"^t_s: scan time goes backwards: t = 0.5 s after t = 1 s$"):
        tracker.step(0.5, GOOD)
    with pytest.raises(ValueError, match=r"^t_s: scan time must be finite, got NaN$"):
        tracker.step(float("nan"), GOOD)
    tracker.step(1.1, GOOD)
    tracker.step(1.2, GOOD)
    with pytest.raises(ValueError, match="goes backwards"):
        tracker.step(1.15, GOOD)


def test_unknown_names_use_the_libraries_messages(estimator_bin):
    with pytest.raises(ValueError) as e:
        ycoo_tracker.Tracker(**RADAR, algo="nope")
    msg = str(e.value)
    assert msg.startswith("algo: unknown track filter 'nope' (one of: ")
    assert all(a in msg for a in ycoo_tracker.ALGOS)
    r = run_cli(estimator_bin, "track", "--algo", "nope", "--input", "x", "--output", "y",
                check=False)
    assert msg[len("algo: "):] in r.stderr
    with pytest.raises(ValueError, match="^algo: algorithm 'ycoo' cannot start tracks"):
        ycoo_tracker.Tracker(**RADAR, algo="ycoo")
    with pytest.raises(ValueError) as e:
        ycoo_tracker.Tracker(**RADAR, association="hungarian")
    msg = str(e.value)
    assert msg.startswith("association: unknown association 'hungarian' (one of: ")
    assert all(a in msg for a in ycoo_tracker.ASSOCIATIONS)
    with pytest.raises(ValueError, match="^fov: "):
        ycoo_tracker.Tracker(**RADAR, fov=(10.0, 0.0, 0.0, 10.0))
    with pytest.raises(TypeError):
        ycoo_tracker.Tracker(**RADAR, algo=3)


@pytest.mark.parametrize("keyword,flag,value", [
    ("sigma_m", "--meas-sigma-m", 0.0),
    ("sigma_m", "--meas-sigma-m", float("nan")),
    ("p_detect", "--p-detect", 1.5),
    ("clutter_per_scan", "--clutter-per-scan", -1.0),
    ("rate_hz", "--rate-hz", 0.0),
    ("threads", "--threads", 0),
])
def test_out_of_range_options_have_the_cli_message(estimator_bin, crossing, tmp_path, keyword,
                                                   flag, value):
    kwargs = dict(RADAR)
    kwargs[keyword] = value
    with pytest.raises(ValueError) as e:
        ycoo_tracker.Tracker(**kwargs)
    cli_value = {0.0: "0", 1.5: "1.5", -1.0: "-1"}.get(value, str(value))
    cli_value = "NaN" if value != value else cli_value
    expected = cli_error(estimator_bin, "track", "--input", crossing[0], "--output",
                         tmp_path / "t.csv", f"{flag}={cli_value}")
    assert str(e.value) == expected.replace(flag, keyword, 1)
    with pytest.raises(ValueError) as e2:
        ycoo_tracker.track_csv(crossing[0], tmp_path / "t.csv", **kwargs)
    assert str(e2.value) == str(e.value)
    assert not (tmp_path / "t.csv").exists()


def test_track_csv_file_errors_match_the_cli(estimator_bin, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x_meas,y_meas\n0,1,2\n0.1,abc,2\n")
    out = tmp_path / "out.csv"
    with pytest.raises(ValueError) as e:
        ycoo_tracker.track_csv(bad, out, **RADAR)
    expected = cli_error(estimator_bin, "track", "--input", bad, "--output", out,
                         "--meas-sigma-m", 0.5, "--clutter-per-scan", 1)
    assert str(e.value) == expected
    assert ":3: column `x_meas`" in str(e.value)
    assert not out.exists()

    back = tmp_path / "back.csv"
    back.write_text("t,x_meas,y_meas\n1,1,2\n0.5,1,2\n")
    with pytest.raises(ValueError, match="time goes backwards") as e:
        ycoo_tracker.track_csv(back, out, **RADAR)
    assert str(e.value) == cli_error(estimator_bin, "track", "--input", back, "--output", out,
                                     "--meas-sigma-m", 0.5, "--clutter-per-scan", 1)

    with pytest.raises(FileNotFoundError) as e:
        ycoo_tracker.track_csv(tmp_path / "missing.csv", out, **RADAR)
    assert "missing.csv" in str(e.value)
    with pytest.raises(ValueError, match="^tracks_csv: output .* is the input"):
        ycoo_tracker.track_csv(bad, bad, **RADAR)
    with pytest.raises(ValueError, match="^tracks_csv: output .* is a directory"):
        ycoo_tracker.track_csv(bad, tmp_path, **RADAR)
    assert not out.exists()


def test_gospa_arguments():
    a = np.array([[0.0, 0.0]])
    assert ycoo_tracker.gospa(a, a)["distance"] == 0.0
    assert ycoo_tracker.gospa(a, np.empty((0, 2)))["distance"] == 2.5
    with pytest.raises(ValueError, match="^alpha 1 must be 2"):
        ycoo_tracker.gospa(a, a, alpha=1)
    with pytest.raises(ValueError, match="^c 0 must be finite and > 0"):
        ycoo_tracker.gospa(a, a, c=0)
    with pytest.raises(ValueError, match="^p 0.5 must be finite and >= 1"):
        ycoo_tracker.gospa(a, a, p=0.5)
    with pytest.raises(ValueError, match="^truth: row 0 is not finite"):
        ycoo_tracker.gospa(a, [[np.nan, 0.0]])
    with pytest.raises(ValueError, match=r"^tracks: expected an \(n, 2\) array"):
        ycoo_tracker.gospa(np.zeros((2, 3)), a)


def test_a_run_of_bad_calls_leaves_the_interpreter_alive():
    """The same calls in a fresh interpreter: it exits normally."""
    code = """
import numpy as np, ycoo_tracker
t = ycoo_tracker.Tracker(0.5, 0.9, 1.0, rate_hz=10)
for bad in (np.zeros((3, 3)), [[np.nan, 1]], "x", None, np.zeros((1, 2), dtype=complex)):
    try:
        t.step(0.0, bad)
    except (ValueError, TypeError):
        pass
for t_s in (float("nan"), float("inf")):
    try:
        t.step(t_s, [])
    except ValueError:
        pass
a = t.step(0.0, [[0.0, 0.0]])
b = ycoo_tracker.Tracker(0.5, 0.9, 1.0, rate_hz=10).step(0.0, [[0.0, 0.0]])
print(list(a.id) == list(b.id) and np.array_equal(a.x_m, b.x_m))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "True"
