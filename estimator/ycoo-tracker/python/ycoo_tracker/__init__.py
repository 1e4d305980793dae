"""ycoo_tracker: the project's multi-target vehicle tracker (Rust, ``estimator/multi-target``).

* :class:`Tracker`: one radar scan per ``step(t_s, detections)``, ``detections`` an ``(n, 2)``
  array of x, y in metres; returns the confirmed tracks as :class:`Tracks` (numpy arrays).
* :func:`track_csv`: ``estimator track`` over files (the same loop, the same bytes).
* :func:`gospa`: GOSPA of one scan (alpha = 2).
* :mod:`ycoo_tracker.stonesoup`: :class:`~ycoo_tracker.stonesoup.YcooTracker`, a Stone Soup
  ``Tracker`` (needs the ``stonesoup`` extra).

``ALGOS`` and ``ASSOCIATIONS`` list the names the library accepts, ``DEFAULT_ALGO`` and
``DEFAULT_ASSOCIATION`` are what ``estimator track`` uses without flags.
"""

import numpy as np

from ._native import (
    ALGOS,
    ASSOCIATIONS,
    DEFAULT_ALGO,
    DEFAULT_ASSOCIATION,
    Tracker,
    Tracks,
    __version__,
    gospa,
    track_csv,
)



def cv_states(tracks: Tracks) -> tuple[np.ndarray, np.ndarray]:
    """The tracks in constant-velocity form, as Stone Soup's ``ConstantVelocity`` models hold a
    state: means ``(n, 4)`` of ``[x, vx, y, vy]`` and covariances ``(n, 4, 4)``.

    ``vx = v cos(psi)``, ``vy = v sin(psi)``. The covariance's position block is the track's
    ``[[var_x, cov_xy], [cov_xy, var_y]]``; its velocity block is ``J diag(v_sigma^2,
    psi_sigma^2) J^T`` with ``J = [[cos psi, -v sin psi], [sin psi, v cos psi]]`` (first order);
    the position-velocity terms are 0 (the tracker reports no such cross terms). A track without
    a covariance (``ycoo-robust``) has NaN there.
    """
    v = tracks.v_mps
    c, s = np.cos(tracks.psi_rad), np.sin(tracks.psi_rad)
    means = np.stack([tracks.x_m, v * c, tracks.y_m, v * s], axis=1)
    var_v = tracks.v_sigma_mps ** 2
    var_vpsi = (v * tracks.psi_sigma_rad) ** 2
    covs = np.zeros((len(v), 4, 4))
    covs[:, 0, 0] = tracks.var_x_m2
    covs[:, 2, 2] = tracks.var_y_m2
    covs[:, 0, 2] = covs[:, 2, 0] = tracks.cov_xy_m2
    covs[:, 1, 1] = var_v * c * c + var_vpsi * s * s
    covs[:, 3, 3] = var_v * s * s + var_vpsi * c * c
    covs[:, 1, 3] = covs[:, 3, 1] = (var_v - var_vpsi) * c * s
    return means, covs


__all__ = [
    "ALGOS",
    "ASSOCIATIONS",
    "DEFAULT_ALGO",
    "DEFAULT_ASSOCIATION",
    "Tracker",
    "Tracks",
    "__version__",
    "cv_states",
    "gospa",
    "track_csv",
]
