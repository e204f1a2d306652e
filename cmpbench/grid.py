"""The waypoint grid: every path the runner judges and stores lies on it.

A planner's float64 waypoints carry ~52 bits of mantissa that no tolerance looks at and that do
not compress, so the runner moves each coordinate to the nearest multiple of a per-coordinate
step before the validator sees it; the judged path and the stored path are then the same
array, and an archive can store small integers instead of floats (``cmpbench.rescore``).

The step of coordinate ``j`` is the power of two ``h_j = 2**(floor(log2(hi_j - lo_j)) - BITS)``
with the scenario's bounds ``[lo_j, hi_j]``: between 2**-(BITS+1) and 2**-BITS of the box. A
coordinate moves to the nearest grid point, by at most half a step (2**-(BITS+1) of the box: for
the 12-unit box of the geometric scenarios 5.6e-9, for a joint over 2π 2.9e-9 rad), except that
one inside its bounds stays inside them: within half a step of a bound that is not a grid point,
it moves to the grid point inside, by less than one step. Both are far below every scenario's
tolerance, goal radius and resolution. Because ``h_j`` is a power of two, ``q / h_j`` and
``k * h_j`` are exact in float64: the integer indices ``k`` and the floats ``k * h_j`` determine
each other bit for bit, on every machine.
"""
from __future__ import annotations

import numpy as np

#: Grid points per box width (to within a factor of 2): 2**BITS.
BITS = 30


def has_grid(bounds: np.ndarray) -> bool:
    """Whether ``bounds`` (``[m, 2]``) define a grid: finite, with ``lo < hi`` in every coordinate.
    Paths of a scenario without one are judged and stored as returned."""
    bounds = np.asarray(bounds, dtype=np.float64)
    width = bounds[:, 1] - bounds[:, 0] if bounds.ndim == 2 and bounds.shape[1] == 2 else np.zeros(0)
    return width.size > 0 and bool(np.all(np.isfinite(bounds)) and np.all(width > 0))


def grid_step(bounds: np.ndarray) -> np.ndarray:
    """Per-coordinate step ``h`` (float64 powers of two) for ``bounds`` of shape ``[m, 2]``."""
    if not has_grid(bounds):
        raise ValueError(f"the waypoint grid needs finite bounds with lo < hi; got {np.asarray(bounds).tolist()}")
    bounds = np.asarray(bounds, dtype=np.float64)
    _, exponent = np.frexp(bounds[:, 1] - bounds[:, 0])   # width = mantissa * 2**exponent, mantissa in [0.5, 1)
    return np.ldexp(1.0, exponent - 1 - BITS)


def on_grid(waypoints, bounds: np.ndarray) -> bool:
    """Whether ``waypoints`` can be snapped: a finite real ``[T, m]`` array for ``m`` bounded
    coordinates, each within 2**52 grid steps of 0 (so that its index is an exact float64)."""
    wp = np.asarray(waypoints)
    real = np.issubdtype(wp.dtype, np.integer) or np.issubdtype(wp.dtype, np.floating)
    if not (real and has_grid(bounds) and wp.ndim == 2 and wp.shape[1] == len(bounds)):
        return False
    wp = wp.astype(np.float64)
    return bool(np.all(np.isfinite(wp)) and np.all(np.abs(wp) < 2.0 ** 52 * grid_step(bounds)))


def grid_indices(waypoints: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The int64 grid indices ``k`` of the nearest grid points (in-bounds coordinates stay in bounds)."""
    bounds = np.asarray(bounds, dtype=np.float64)
    h = grid_step(bounds)
    q = np.asarray(waypoints, dtype=np.float64)
    k = np.rint(q / h)
    inside = (q >= bounds[:, 0]) & (q <= bounds[:, 1])
    k = np.where(inside, np.clip(k, np.ceil(bounds[:, 0] / h), np.floor(bounds[:, 1] / h)), k)
    return k.astype(np.int64)


def from_indices(k: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The float64 waypoints ``k * h`` (exact)."""
    return np.asarray(k, dtype=np.int64).astype(np.float64) * np.asarray(step, dtype=np.float64)


def snap(waypoints, bounds: np.ndarray):
    """``waypoints`` moved to the grid (float64 ``[T, m]``), or unchanged when :func:`on_grid`
    says they cannot be (wrong shape, NaN or inf): the validator rejects those as they are."""
    if waypoints is None or not on_grid(waypoints, bounds):
        return waypoints
    return from_indices(grid_indices(waypoints, bounds), grid_step(bounds))
