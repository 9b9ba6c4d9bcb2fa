"""One interface to every plane estimator: ``fit_plane(sweep_or_points, method, **options)``.

============ ===================================================================== ====== ======
method       what                                                                  needs  robust
============ ===================================================================== ====== ======
``pca``      the paper's PCA (Sec. 3.1): mean point, smallest eigenvector          points no
``ransac``   the paper's RANSAC (Sec. 4.3): N = 4 three-point planes, most inliers points yes*
``msac``     MSAC scoring, adaptive N, batched hypotheses, LS refit on inliers     points yes
``hough``    the paper's (alpha, beta, d) accumulator, coarse-to-fine, LS refit    points yes
``range_ml`` ML plane for noise along each beam (Gauss-Newton in range space)      Sweep  no
``minimax``  Chebyshev (L-inf) plane in range space, LP                            Sweep  no
============ ===================================================================== ====== ======

(*) the paper's N = 4 assumes 95.5 % inliers; with more outliers it fails more often, and its
3-point plane is far less accurate than a refit.

Every method returns a PlaneEstimate (plane_fit.py) with the normal turned toward the sensor
(the mean beam origin of a Sweep, else ``viewpoint``, else the frame origin), and raises the typed
errors of geometry.py (InsufficientPointsError, NonFiniteInputError, CoincidentPointsError,
CollinearPointsError) for input that does not define a plane; range_ml and minimax given bare
points raise BeamsRequiredError. Options are each method's keyword arguments (see
``describe()`` or the functions' docs); an unknown option raises TypeError.

Pure numpy/scipy, no rclpy.
"""

from __future__ import annotations

import inspect
import time

import numpy as np

from hlrf_geometry.geometry import GeometryError, Sweep

from .fit_common import DEFAULT_SIGMA, BeamsRequiredError, finish, split_input  # noqa: F401
from .hough import hough_fit
from .plane_fit import PlaneEstimate, beams_batch, pca_fit, pca_fit_batch
from .range_fit import minimax_fit, range_ml_batch, range_ml_fit
from .ransac import msac_fit, ransac_fit, ransac_iterations  # noqa: F401


class UnknownMethodError(ValueError):
    """fit_plane was asked for a method that is not in METHODS."""


def pca_estimate(data, viewpoint=None) -> PlaneEstimate:
    """The paper's PCA plane on a Sweep's points (normal toward the mean beam origin) or on bare
    points (toward ``viewpoint``, default the frame origin); inliers = all points."""
    t0 = time.perf_counter()
    points, _, viewpoint = split_input(data, viewpoint)
    est = pca_fit(points, viewpoint=viewpoint)
    est.inliers = np.ones(est.num_points, dtype=bool)
    est.compute_time = time.perf_counter() - t0
    return est


METHODS = {
    "pca": pca_estimate,
    "ransac": ransac_fit,
    "msac": msac_fit,
    "hough": hough_fit,
    "range_ml": range_ml_fit,
    "minimax": minimax_fit,
}

# Methods that need each point's beam (origin, direction): they take a Sweep only.
NEEDS_BEAMS = frozenset({"range_ml", "minimax"})
# Methods that stay on the plate with gross outliers (tested in test/test_estimators.py).
ROBUST = frozenset({"msac", "hough"})


def fit_plane(data, method: str = "pca", **options) -> PlaneEstimate:
    """Fits a plane to a Sweep or an (n, 3) array of points with ``method`` (a key of METHODS)
    and its ``options``; see the module doc."""
    try:
        fn = METHODS[method]
    except KeyError:
        raise UnknownMethodError(
            f"unknown plane method {method!r}; choose one of {sorted(METHODS)}"
        ) from None
    return fn(data, **options)


def describe() -> dict[str, dict[str, object]]:
    """Each method's options and their defaults."""
    out = {}
    for name, fn in METHODS.items():
        sig = inspect.signature(fn)
        out[name] = {k: v.default for k, v in list(sig.parameters.items())[1:]}
    return out


# Methods fit_planes_batch runs on a whole batch at once (the others loop over the trials).
BATCHED = frozenset({"pca", "range_ml"})


def fit_planes_batch(
    origins,
    directions,
    ranges,
    method: str = "pca",
    valid=None,
    on_error: str = "raise",
    **options,
):
    """``method`` on T sweeps over the same n beams (``origins``, ``directions`` (n, 3),
    ``ranges`` (T, n), ``valid`` (T, n); the layout of plane_fit.pca_fit_batch). pca and
    range_ml run batched (pca_fit_batch, range_ml_batch: no loop over trials); every other
    method is fit_plane on each trial's Sweep in turn, with ``options``. ``on_error="nan"``: a
    trial whose fit raises a GeometryError (e.g. ransac's inliers on one line) gets NaN
    instead of stopping the batch.

    Returns (normals (T, 3), offsets (T,)), the normals toward the mean beam origin."""
    if on_error not in ("raise", "nan"):
        raise ValueError(f"on_error must be 'raise' or 'nan', got {on_error!r}")
    if method not in METHODS:
        raise UnknownMethodError(
            f"unknown plane method {method!r}; choose one of {sorted(METHODS)}"
        )
    if method == "pca":
        n, c, _, _ = pca_fit_batch(origins, directions, ranges, valid, **options)
        return n, c
    if method == "range_ml":
        return range_ml_batch(origins, directions, ranges, valid, **options)
    o, u, r, w, _, ref = beams_batch(origins, directions, ranges, valid)
    o = o + ref
    keep = w > 0
    normals = np.empty((r.shape[0], 3))
    offsets = np.empty(r.shape[0])
    for t in range(r.shape[0]):
        k = keep[t]
        rt, ot, ut = r[t][k], o[k], u[k]
        sweep = Sweep(
            points=ot + rt[:, None] * ut,
            origins=ot,
            directions=ut,
            ranges=rt,
            scan_index=np.zeros(rt.shape[0], dtype=int),
            wrist_angles=np.zeros(1),
        )
        try:
            est = fit_plane(sweep, method, **options)
        except GeometryError:
            if on_error == "raise":
                raise
            normals[t], offsets[t] = np.nan, np.nan
            continue
        normals[t], offsets[t] = est.normal, est.offset
    return normals, offsets
