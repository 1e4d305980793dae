"""Type stubs of the extension module (``src/lib.rs``); ``ycoo_tracker`` re-exports it."""

from os import PathLike
from typing import TypedDict

import numpy as np
import numpy.typing as npt

ALGOS: list[str]
"""Track filters the library accepts (``traffic-imm`` first, the default)."""
ASSOCIATIONS: list[str]
"""Associations the library accepts."""
DEFAULT_ALGO: str
DEFAULT_ASSOCIATION: str
"""``estimator track``'s default association (used when ``association`` is None)."""
__version__: str

class Tracks:
    """The confirmed tracks of one scan: one array per quantity, one element per track, ordered
    by id. The five spread arrays are NaN for a filter without a covariance (``ycoo-robust``);
    the traffic IMM, EKF and IMM have one."""

    t_s: float
    """The scan's time, s."""
    step_s: float
    """Wall time of the library's ``Tracker::step`` for this scan, s (what ``estimator track``
    reports per scan; the binding's own work is not in it)."""
    id: npt.NDArray[np.uint64]
    """Track ids, stable from scan to scan, never reused."""
    x_m: npt.NDArray[np.float64]
    y_m: npt.NDArray[np.float64]
    v_mps: npt.NDArray[np.float64]
    """Speed, m/s."""
    psi_rad: npt.NDArray[np.float64]
    """Heading, rad (0 = +x, counter-clockwise)."""
    var_x_m2: npt.NDArray[np.float64]
    var_y_m2: npt.NDArray[np.float64]
    cov_xy_m2: npt.NDArray[np.float64]
    v_sigma_mps: npt.NDArray[np.float64]
    psi_sigma_rad: npt.NDArray[np.float64]
    def __len__(self) -> int: ...

class Tracker:
    """The multi-target tracker (``multi_target::Tracker``, built as ``estimator track`` builds
    it), one scan per :meth:`step`.

    Args:
        sigma_m: per-axis position noise sigma of a detection, m (finite, > 0).
        p_detect: probability that a vehicle in view is detected in a scan, in (0, 1].
        clutter_per_scan: mean number of false detections per scan (finite, >= 0).
        algo: the filter of each track, one of :data:`ALGOS`.
        association: how confirmed tracks take the detections, one of :data:`ASSOCIATIONS`;
            None: :data:`DEFAULT_ASSOCIATION`.
        fov: the radar's field of view ``(x_min, x_max, y_min, y_max)``, m: makes the clutter
            density exact (without it, the clutter is spread over the detections' extent).
        rate_hz: radar scans per second, in (0, 10000]. None: the time between the first two
            scans (the first scan is then held until the second arrives; no track is confirmed
            from one scan, so the first step returns no track either way).
        threads: threads for prediction, gating and update, 1..=256.

    Raises:
        ValueError: an argument out of range or an unknown name (the message names it).
    """

    def __init__(
        self,
        sigma_m: float,
        p_detect: float,
        clutter_per_scan: float,
        algo: str = "traffic-imm",
        association: str | None = None,
        fov: tuple[float, float, float, float] | None = None,
        rate_hz: float | None = None,
        threads: int = 1,
    ) -> None: ...
    def step(self, t_s: float, detections: npt.ArrayLike) -> Tracks:
        """Tracks one scan and returns its confirmed tracks. The GIL is released meanwhile.

        Args:
            t_s: the scan's time, s: finite, never before the previous scan's.
            detections: an ``(n, 2)`` array of x, y in metres (float64 is used as it is;
                anything else goes through ``numpy.asarray(..., dtype=float64)``); an empty
                array of any shape is a scan without detection.

        Raises:
            ValueError: a non-finite or backward ``t_s``, a wrong shape, a non-finite
                coordinate (the tracker is unchanged).
            TypeError: ``detections`` is not numeric.
            RuntimeError: the library failed inside (the tracker is then unusable).
        """
    @property
    def tracks_started(self) -> int:
        """Tracks started so far (tentative ones included)."""
    @property
    def period_s(self) -> float | None:
        """The radar period the tracker was built for (None before the period is known)."""
    @property
    def meas_sigma_m(self) -> float:
        """The detection sigma in use: learnt from the innovations by the default tracker."""
    @property
    def algo(self) -> str: ...
    @property
    def association(self) -> str: ...

class TrackCsvSummary(TypedDict):
    algo: str
    association: str
    n_scans: int
    n_detections: int
    nan_rows: int
    tracks_started: int
    n_rows: int
    n_jpda_approximate: int
    period_s: float
    step_median_s: float
    step_p99_s: float
    learnt_meas_sigma_m: float | None
    learnt_rates: tuple[float, float] | None

def track_csv(
    detections_csv: str | PathLike[str],
    tracks_csv: str | PathLike[str],
    sigma_m: float,
    p_detect: float,
    clutter_per_scan: float,
    algo: str = "traffic-imm",
    association: str | None = None,
    fov: tuple[float, float, float, float] | None = None,
    rate_hz: float | None = None,
    threads: int = 1,
) -> TrackCsvSummary:
    """``estimator track --input detections_csv --output tracks_csv ...``: the same loop
    (``multi_target::track_csv``), the same file bit for bit, written only when the whole run
    succeeded. ``rate_hz`` None: the median time between the first 64 scans. The GIL is
    released during the run; Ctrl-C stops it (within 64 scans) with nothing written.

    Raises:
        ValueError: an argument out of range or an unknown name, a malformed detections CSV
            (file, line, column), a time going backwards, ``tracks_csv`` a directory or the input.
        FileNotFoundError, PermissionError, OSError: reading or writing the files.
    """

class Gospa(TypedDict):
    distance: float
    localisation: float
    missed: float
    false: float
    n_assigned: int
    n_missed: int
    n_false: int

def gospa(
    tracks: npt.ArrayLike,
    truth: npt.ArrayLike,
    c: float = 5.0,
    p: float = 1.0,
    alpha: float = 2.0,
) -> Gospa:
    """GOSPA of one scan (``multi_target::gospa``) between estimated and true positions, each an
    ``(n, 2)`` array of x, y in metres: ``(localisation + missed + false)^(1/p)`` with
    ``c^p / 2`` per missed truth and per false track.

    Raises:
        ValueError: ``c`` not > 0, ``p`` < 1, ``alpha`` other than 2, a wrong shape, NaN.
    """
