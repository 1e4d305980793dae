"""Shared fixtures: the repository, the `estimator` binary, exported scenes, CSV readers.

The binary is ESTIMATOR_BIN or the workspace's target/release/estimator (launch/test.sh has
built it before the Python tests run; if it is missing it is built here). Optional modules are
skipped when missing, except in CI (CI=true), where a missing module fails the test.
"""

import csv
import datetime
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
START = datetime.datetime(2025, 1, 1)


def stamp(t_s):
    return START + datetime.timedelta(seconds=t_s)


def require(module):
    """Import `module`; skip without it, except in CI, where it must be there."""
    if os.environ.get("CI") == "true":
        return __import__(module)
    return pytest.importorskip(module)


@pytest.fixture(scope="session")
def estimator_bin():
    path = pathlib.Path(os.environ.get("ESTIMATOR_BIN", ROOT / "target/release/estimator"))
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--locked", "-p", "estimator"],
                       cwd=ROOT, check=True)
    return path


def run_cli(estimator_bin, *args, check=True):
    return subprocess.run([str(estimator_bin), *map(str, args)], capture_output=True,
                          text=True, check=check)


@pytest.fixture(scope="session")
def crossing(estimator_bin, tmp_path_factory):
    """The shipped `crossing` scene, seed 1: (detections CSV, truth CSV)."""
    d = tmp_path_factory.mktemp("crossing")
    det, truth = d / "det.csv", d / "truth.csv"
    run_cli(estimator_bin, "traffic", "export", "--scene", "crossing", "--seed", "1",
            "--detections", det, "--truth", truth)
    return det, truth


#: The crossing scene's radar (`estimator traffic list`): sigma 0.3 m, P_D 0.9, 8 clutter/scan.
CROSSING_RADAR = {"sigma_m": 0.3, "p_detect": 0.9, "clutter_per_scan": 8.0}


def read_scans(path):
    """A detections CSV as [(t_s, (n, 2) array)], NaN rows dropped (as the CLI's reader does)."""
    scans = []
    with open(path, newline="") as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            t = float(row["t"])
            if not scans or scans[-1][0] != t:
                scans.append((t, []))
            x, y = float(row["x_meas"] or "nan"), float(row["y_meas"] or "nan")
            if not (math.isnan(x) or math.isnan(y)):
                scans[-1][1].append((x, y))
    return [(t, np.array(rows, dtype=float).reshape(-1, 2)) for t, rows in scans]


def read_rows(path, key):
    """A truth or tracks CSV as {t: [row dict of floats]}, in file order."""
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            out.setdefault(float(row["t"]), []).append({k: float(v) for k, v in row.items()})
    return out
