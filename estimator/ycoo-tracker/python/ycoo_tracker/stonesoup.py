"""A Stone Soup ``Tracker`` over the project's tracker: ``YcooTracker`` works where Stone Soup's
``MultiTargetTracker`` does (iterate it over a detector; ``update_tracker(time, detections)``;
metric managers; plotting). Needs Stone Soup (``pip install 'ycoo-tracker[stonesoup]'``).

Each scan's detections are read as Cartesian positions: for a detection with a linear
measurement model (``LinearGaussian``: its ``mapping`` says which state dimensions it measures)
the entries measuring state dimensions 0 and 2 (x and y of Stone Soup's constant-velocity
layout), for one with a reversible non-linear model (``CartesianToBearingRange`` and the like)
its ``inverse_function``, for one without a model its first two entries. A scan's detections
come as a set, in no stable order, and the tracker's ids and tie-breaks follow the order of its
input, so they are sorted by x, then y (``sorted_positions``): the same scans give the same
tracks in every run. Each confirmed track
of a scan is one ``Track`` object, the same object for the same track id at every scan (its
``id`` is our id as a string, ``Track.metadata['ycoo_id']`` the integer), appended one
``GaussianState`` per scan in which the track is confirmed: ``[x, vx, y, vy]`` and its
covariance (``ycoo_tracker.cv_states``).
"""

from __future__ import annotations

import datetime
from collections.abc import Iterator

import numpy as np

try:
    from stonesoup.base import Property
    from stonesoup.reader.base import DetectionReader
    from stonesoup.tracker.base import Tracker as _StoneSoupTracker
    from stonesoup.types.array import CovarianceMatrix, StateVector
    from stonesoup.types.state import GaussianState
    from stonesoup.types.track import Track
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "ycoo_tracker.stonesoup needs Stone Soup: pip install 'ycoo-tracker[stonesoup]'"
    ) from e

from . import DEFAULT_ALGO, Tracker, cv_states

#: The state dimensions of x and y in the tracks' states (Stone Soup's constant-velocity layout).
POSITION_MAPPING = (0, 2)


def _position_indices(model) -> tuple[int, int] | None:
    """Where x and y sit in the measurement vector of a linear model (None: not linear)."""
    mapping = getattr(model, "mapping", None)
    if mapping is None or not hasattr(model, "matrix"):
        return None
    mapping = [int(m) for m in mapping]
    try:
        return mapping.index(POSITION_MAPPING[0]), mapping.index(POSITION_MAPPING[1])
    except ValueError:
        raise ValueError(
            f"detections: measurement model {type(model).__name__} with mapping {tuple(mapping)}"
            f" does not measure x and y (state dimensions {POSITION_MAPPING})"
        ) from None


def sorted_positions(xy: np.ndarray) -> np.ndarray:
    """The rows of an ``(n, 2)`` array of positions sorted by x, then y."""
    return xy[np.lexsort((xy[:, 1], xy[:, 0]))]


class YcooTracker(_StoneSoupTracker):
    """The project's multi-target tracker as a Stone Soup tracker (module docs).

    Iterating it pulls ``(time, detections)`` from :attr:`detector` and yields ``(time,
    tracks)``, ``tracks`` the set of tracks confirmed at that scan (:attr:`tracks`);
    :attr:`all_tracks` keeps every track ever confirmed.
    """

    sigma_m: float = Property(doc="Per-axis position noise sigma of a detection, m.")
    p_detect: float = Property(doc="Probability that a vehicle in view is detected in a scan.")
    clutter_per_scan: float = Property(default=0.0, doc="Mean false detections per scan.")
    detector: DetectionReader = Property(
        default=None, doc="Where the scans come from (not needed for update_tracker).")
    algo: str = Property(default=DEFAULT_ALGO, doc="The filter of each track (ycoo_tracker.ALGOS).")
    association: str = Property(
        default=None, doc="gnn, jpda, ... (ycoo_tracker.ASSOCIATIONS); None: the default.")
    fov: tuple = Property(
        default=None, doc="Field of view (x_min, x_max, y_min, y_max), m: exact clutter density.")
    rate_hz: float = Property(
        default=None, doc="Scans per second; None: the time between the first two scans.")
    threads: int = Property(default=1, doc="Threads for prediction, gating and update.")
    epoch: datetime.datetime = Property(
        default=None,
        doc="Time zero of the tracker's clock (the scans' times are seconds after it); None: "
            "the first scan's timestamp.")

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._native = Tracker(
            self.sigma_m, self.p_detect, self.clutter_per_scan, algo=self.algo,
            association=self.association, fov=self.fov, rate_hz=self.rate_hz,
            threads=self.threads)
        self._epoch = self.epoch
        self._tracks: set[Track] = set()
        self._by_id: dict[int, Track] = {}
        self._linear: dict[int, tuple[int, int] | None] = {}
        self.detector_iter = None

    @property
    def tracks(self) -> set[Track]:
        """The tracks confirmed at the last scan."""
        return self._tracks

    @property
    def all_tracks(self) -> set[Track]:
        """Every track confirmed at some scan so far."""
        return set(self._by_id.values())

    @property
    def native(self) -> Tracker:
        """The underlying :class:`ycoo_tracker.Tracker`."""
        return self._native

    def __iter__(self) -> Iterator[tuple[datetime.datetime, set[Track]]]:
        if self.detector is None:
            raise AttributeError(
                "Detector has not been set. A detector attribute is required to iterate over a "
                "tracker.")
        if self.detector_iter is None:
            self.detector_iter = iter(self.detector)
        return self

    def __next__(self) -> tuple[datetime.datetime, set[Track]]:
        if self.detector_iter is None:
            iter(self)
        time, detections = next(self.detector_iter)
        return self.update_tracker(time, detections)

    def _seconds(self, time) -> float:
        if isinstance(time, datetime.datetime):
            if self._epoch is None:
                self._epoch = time
            return (time - self._epoch).total_seconds()
        return float(time)

    def _indices(self, model) -> tuple[int, int] | None:
        key = id(model)
        if key not in self._linear:
            self._linear[key] = _position_indices(model)
        return self._linear[key]

    def _positions(self, detections) -> np.ndarray:
        detections = list(detections)
        if not detections:
            return np.empty((0, 2))
        models = {id(d.measurement_model): d.measurement_model for d in detections}
        if len(models) == 1:
            # One model for the whole scan (the usual case): the vectors in one array.
            (model,) = models.values()
            idx = (0, 1) if model is None else self._indices(model)
            if idx is not None:
                vectors = np.array([d.state_vector for d in detections], dtype=float)
                return sorted_positions(vectors[:, list(idx), 0])
        xy = np.empty((len(detections), 2))
        for k, d in enumerate(detections):
            model = d.measurement_model
            sv = d.state_vector
            idx = (0, 1) if model is None else self._indices(model)
            if idx is not None:
                xy[k] = float(sv[idx[0], 0]), float(sv[idx[1], 0])
            else:
                state = model.inverse_function(d)
                xy[k] = float(state[POSITION_MAPPING[0], 0]), float(state[POSITION_MAPPING[1], 0])
        return sorted_positions(xy)

    def update_tracker(self, time, detections) -> tuple[datetime.datetime, set[Track]]:
        """Tracks one scan (``time``, a set of Stone Soup detections) and returns ``(time,
        tracks)``, as ``MultiTargetTracker.update_tracker`` does."""
        result = self._native.step(self._seconds(time), self._positions(detections))
        means, covs = cv_states(result)
        current = set()
        for k, tid in enumerate(result.id.tolist()):
            track = self._by_id.get(tid)
            if track is None:
                track = Track(id=str(tid), init_metadata={"ycoo_id": tid})
                self._by_id[tid] = track
            track.append(GaussianState(StateVector(means[k]), CovarianceMatrix(covs[k]),
                                       timestamp=time))
            current.add(track)
        self._tracks = current
        return time, current
