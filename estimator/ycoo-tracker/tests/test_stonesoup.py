"""The Stone Soup adapter: the same tracks as the Tracker through Stone Soup's iterator
protocol, one Track object per id, and Stone Soup's GOSPAMetric (through its metric manager)
equal to ours.

GOSPA tolerance: 1e-9 relative (plus 1e-9 m absolute). Both compute the minimum over the same
assignments of the same positions (alpha 2, c 5 m, p 1); they differ only in the order of the
floating-point sums (Stone Soup: scipy's linear_sum_assignment over the full matrix; ours: per
connected component), about 1e-15 relative. Any real disagreement (another assignment, a track
counted missed or false) changes a scan by a multiple of c/2 = 2.5 m or by a whole distance.
"""

import numpy as np
import pytest

import ycoo_tracker
from conftest import CROSSING_RADAR, START, read_rows, read_scans, require, stamp

require("stonesoup")

from stonesoup.base import Property  # noqa: E402
from stonesoup.buffered_generator import BufferedGenerator  # noqa: E402
from stonesoup.measures import Euclidean  # noqa: E402
from stonesoup.metricgenerator.manager import SimpleManager  # noqa: E402
from stonesoup.metricgenerator.ospametric import GOSPAMetric  # noqa: E402
from stonesoup.models.measurement.linear import LinearGaussian  # noqa: E402
from stonesoup.reader.base import DetectionReader  # noqa: E402
from stonesoup.tracker.base import Tracker as StoneSoupTracker  # noqa: E402
from stonesoup.types.detection import Detection  # noqa: E402
from stonesoup.types.groundtruth import GroundTruthPath, GroundTruthState  # noqa: E402
from stonesoup.types.state import GaussianState  # noqa: E402

from ycoo_tracker.stonesoup import YcooTracker, sorted_positions  # noqa: E402

MODEL = LinearGaussian(ndim_state=4, mapping=(0, 2),
                       noise_covar=np.diag([CROSSING_RADAR["sigma_m"] ** 2] * 2))


class ScanDetections(DetectionReader):
    """Scans already read, as Stone Soup detections (the way bench/peers/stonesoup_peer.py
    feeds Stone Soup)."""
    scans: list = Property(doc="(t_s, (n, 2) array) per scan")

    @BufferedGenerator.generator_method
    def detections_gen(self):
        for t_s, xy in self.scans:
            ts = stamp(t_s)
            yield ts, {Detection(np.array([[x], [y]]), timestamp=ts, measurement_model=MODEL)
                       for x, y in xy}


@pytest.fixture(scope="module")
def scans(crossing):
    return read_scans(crossing[0])


@pytest.fixture(scope="module")
def adapter_run(scans):
    """Every (time, tracks) the adapter yields, with each track's state at that time."""
    tracker = YcooTracker(detector=ScanDetections(scans), **CROSSING_RADAR, epoch=START)
    out = []
    for time, tracks in tracker:
        out.append((time, {int(tr.id): (tr, tr.state) for tr in tracks}))
    return tracker, out


def test_the_adapter_is_a_stone_soup_tracker():
    assert issubclass(YcooTracker, StoneSoupTracker)


def test_the_adapter_gives_the_trackers_tracks(scans, adapter_run):
    tracker, out = adapter_run
    assert len(out) == len(scans)
    # The same scans, at the times the adapter sees (Stone Soup's timestamps are whole
    # microseconds) and in its order (a scan is a set: sorted by x, then y), through the plain
    # Tracker.
    native = ycoo_tracker.Tracker(**CROSSING_RADAR)
    n_states = 0
    for (t_s, xy), (time, tracks) in zip(scans, out):
        assert time == stamp(t_s)
        ref = native.step((time - START).total_seconds(), sorted_positions(xy))
        means, covs = ycoo_tracker.cv_states(ref)
        assert sorted(tracks) == ref.id.tolist()
        for k, tid in enumerate(ref.id.tolist()):
            _, state = tracks[tid]
            assert isinstance(state, GaussianState) and state.timestamp == time
            assert np.array_equal(np.asarray(state.state_vector, dtype=float).ravel(), means[k])
            assert np.array_equal(np.asarray(state.covar, dtype=float), covs[k])
            n_states += 1
    assert n_states > 1000
    # One Track object per id, holding one state per scan it was confirmed in.
    seen = {}
    for _, tracks in out:
        for tid, (tr, _) in tracks.items():
            assert seen.setdefault(tid, tr) is tr
    assert set(seen.values()) == tracker.all_tracks
    for tid, tr in seen.items():
        assert len(tr) == sum(tid in tracks for _, tracks in out)
        assert tr.metadata["ycoo_id"] == tid


def test_the_states_are_stone_soup_cv_states(scans):
    """[x, vx, y, vy]: the Tracker's speed and heading as a velocity; a covariance with the
    Tracker's position block, symmetric and positive semi-definite."""
    native = ycoo_tracker.Tracker(**CROSSING_RADAR)
    busiest = max((native.step(t, xy) for t, xy in scans), key=len)
    assert len(busiest) >= 5
    means, covs = ycoo_tracker.cv_states(busiest)
    for k in range(len(busiest)):
        x, vx, y, vy = means[k]
        assert (x, y) == (busiest.x_m[k], busiest.y_m[k])
        assert np.hypot(vx, vy) == pytest.approx(busiest.v_mps[k], rel=1e-12, abs=1e-12)
        if busiest.v_mps[k] > 0.5:
            dpsi = np.arctan2(vy, vx) - busiest.psi_rad[k]
            assert np.cos(dpsi) == pytest.approx(1.0, abs=1e-12)
        p = covs[k]
        assert p[0, 0] == busiest.var_x_m2[k] and p[2, 2] == busiest.var_y_m2[k]
        assert p[0, 2] == busiest.cov_xy_m2[k]
        assert np.array_equal(p, p.T)
        assert np.linalg.eigvalsh(p).min() >= -1e-9 * np.abs(p).max()
        assert p[1, 1] + p[3, 3] == pytest.approx(
            busiest.v_sigma_mps[k] ** 2 + (busiest.v_mps[k] * busiest.psi_sigma_rad[k]) ** 2)


def test_update_tracker_steps_like_iteration(scans, adapter_run):
    _, out = adapter_run
    tracker = YcooTracker(**CROSSING_RADAR, epoch=START)
    det = ScanDetections(scans[:200])
    for (time, dets), (time2, expected) in zip(det, out):
        t, tracks = tracker.update_tracker(time, dets)
        assert t == time2
        assert sorted(int(tr.id) for tr in tracks) == sorted(expected)


def test_stone_soup_gospa_metric_agrees_with_ours(crossing, adapter_run):
    """Stone Soup's metric manager with its GOSPAMetric over the adapter's tracks and the
    truth, against ycoo_tracker.gospa of the same positions at every timestamp."""
    _, truth = crossing
    tracker, out = adapter_run
    truths = {}
    for t_s, rows in read_rows(truth, "id").items():
        for r in rows:
            path = truths.setdefault(int(r["id"]), GroundTruthPath())
            vx, vy = r["v"] * np.cos(r["psi"]), r["v"] * np.sin(r["psi"])
            path.append(GroundTruthState([[r["x"]], [vx], [r["y"]], [vy]], timestamp=stamp(t_s)))
    generator = GOSPAMetric(c=5.0, p=1.0, measure=Euclidean(mapping=[0, 2]))
    manager = SimpleManager(generators=[generator])
    manager.add_data(groundtruth_paths=truths.values(), tracks=tracker.all_tracks)
    metrics = manager.generate_metrics()
    per_time = next(m for m in metrics.values() if m.title == "GOSPA Metrics").value
    theirs = {m.timestamp: m.value for m in per_time}

    truth_at = {}
    for path in truths.values():
        for s in path:
            truth_at.setdefault(s.timestamp, []).append((s.state_vector[0, 0], s.state_vector[2, 0]))
    tracks_at = {time: [(s.state_vector[0, 0], s.state_vector[2, 0]) for _, s in tracks.values()]
                 for time, tracks in out}
    times = sorted(set(truth_at) | {t for t, v in tracks_at.items() if v})
    assert set(theirs) == set(times)
    for time in times:
        ours = ycoo_tracker.gospa(np.array(tracks_at.get(time, [])).reshape(-1, 2),
                                  np.array(truth_at.get(time, [])).reshape(-1, 2))
        for key in ("distance", "localisation", "missed", "false"):
            assert ours[key] == pytest.approx(float(theirs[time][key]), rel=1e-9, abs=1e-9), \
                (time, key)
    mean = np.mean([float(theirs[t]["distance"]) for t in times])
    assert 0.0 < mean < 5.0


def test_stone_soup_plots_the_tracks(adapter_run, tmp_path):
    require("matplotlib")
    import matplotlib
    matplotlib.use("Agg")
    from stonesoup.plotter import Plotter

    tracker, _ = adapter_run
    plotter = Plotter()
    plotter.plot_tracks(tracker.all_tracks, [0, 2], uncertainty=True)
    png = tmp_path / "tracks.png"
    plotter.fig.savefig(png)
    assert png.stat().st_size > 1000
