"""The waypoint grid: every path the runner judges and stores lies on it.

A planner's float64 waypoints carry ~52 bits of mantissa that no check of the judge looks at and
that do not compress, so the runner moves each coordinate to the nearest multiple of a step
``h`` before the validator sees it; the judged path and the stored path are then the same
array, and an archive stores small integers instead of floats (``cmpbench.rescore``).

**The step** of a scenario is the largest power of two with ``sqrt(m) * h <= s * 2**-MARGIN_BITS``,
where ``s = min(tolerance, goal_radius, resolution)`` is the finest length the judge works at and
``m`` the C-space dimension. A coordinate moves to the nearest grid point, by at most ``h / 2``,
except that one inside its bounds stays inside them (within half a step of a bound that is not a
grid point it moves to the grid point inside, by less than ``h``); so a snapped state lies within
``sqrt(m) * h <= 2**-MARGIN_BITS * s`` (Euclidean, C-space) of the returned one: for
``MARGIN_BITS = 10``, a thousandth of the tolerance, the goal radius and the densification step.

**The margin** was measured, not guessed (``benchmarks/grid_margin.py``): the 7 746 paths of the
four published suites, stored under the former grid (2**-30 of the box), were moved onto the grids
of margins 2**-8, 2**-10 and 2**-12 and judged again. At 2**-8, 5 verdicts changed (``cbirrt``
paths that graze an obstacle closer than the move); at 2**-10 and 2**-12, none did. 2**-10 is the
coarsest of those that the certifier judges like the original, and each halving of the step
saves about a tenth of an archive.

**Two grids.** The runner first moves a path to a coarse grid, of margin ``2**-COARSE_BITS``, and
judges it there; only a path the certifier does not accept on the coarse grid is moved to the fine
grid (``MARGIN_BITS``) instead and judged again (:func:`cmpbench.validator.judge_on_grid`). Each
stored path is thus on the coarsest of the two grids at which the judge accepts it, and a
coarse path costs an archive about ``MARGIN_BITS - COARSE_BITS`` bits less per coordinate (the
archive finds the grid of each path itself). A path counts as a success when either of its two
snaps is certified: one within ``2**-COARSE_BITS`` of the judge's finest length of a certified
path, where the fine grid alone allowed ``2**-MARGIN_BITS``. That margin was measured too
(``benchmarks/grid_margin.py --bits 2,4``): of the published paths the judge refused on the fine
grid, none is accepted on the grid of margin ``2**-4``, and two (of 1 046) on that of ``2**-2``.

Because ``h`` is a power of two, ``q / h`` and ``k * h`` are exact in float64: the integer
indices ``k`` and the floats ``k * h`` determine each other bit for bit, on every machine.
Archives record their step, so paths stored under an earlier grid read back exactly as they
were judged.
"""
from __future__ import annotations

import math

import numpy as np

#: A snapped state lies within ``2**-MARGIN_BITS`` of ``min(tolerance, goal_radius, resolution)``
#: of the state a planner returned (see the module docstring for how it was chosen).
MARGIN_BITS = 10
#: The coarse grid the runner judges a path on first (a state moves by at most a sixteenth of that length).
COARSE_BITS = 4


def judged_scale(scenario) -> float:
    """The finest length the judge works at: ``min(tolerance, goal_radius, resolution)``."""
    return float(min(scenario.tolerance, scenario.goal_radius, scenario.resolution))


def grid_step(scenario, margin_bits: int = MARGIN_BITS) -> np.ndarray:
    """The step ``h`` of every coordinate (float64 ``[m]``, one power of two) of ``scenario``'s grid
    of margin ``2**-margin_bits`` (the fine grid unless told)."""
    scale = judged_scale(scenario)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"{scenario.id}: the waypoint grid needs a positive, finite tolerance, goal_radius and "
                         f"resolution; got {scale}")
    exponent = math.floor(math.log2(scale * 2.0 ** -margin_bits / math.sqrt(scenario.dim)))
    return np.full(scenario.dim, math.ldexp(1.0, exponent))


def on_grid(waypoints, step: np.ndarray) -> bool:
    """Whether ``waypoints`` can be snapped: a finite real ``[T, m]`` array for ``m = len(step)``
    coordinates, each within 2**52 grid steps of 0 (so that its index is an exact float64)."""
    wp = np.asarray(waypoints)
    real = np.issubdtype(wp.dtype, np.integer) or np.issubdtype(wp.dtype, np.floating)
    if not (real and wp.ndim == 2 and wp.shape[1] == len(step)):
        return False
    wp = wp.astype(np.float64)
    return bool(np.all(np.isfinite(wp)) and np.all(np.abs(wp) < 2.0 ** 52 * step))


def grid_indices(waypoints: np.ndarray, step: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The int64 grid indices ``k`` of the nearest grid points (in-bounds coordinates stay in bounds)."""
    bounds = np.asarray(bounds, dtype=np.float64)
    q = np.asarray(waypoints, dtype=np.float64)
    k = np.rint(q / step)
    inside = (q >= bounds[:, 0]) & (q <= bounds[:, 1])
    with np.errstate(invalid="ignore"):                      # an infinite bound clips nothing
        k = np.where(inside, np.clip(k, np.ceil(bounds[:, 0] / step), np.floor(bounds[:, 1] / step)), k)
    return k.astype(np.int64)


def from_indices(k: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The float64 waypoints ``k * h`` (exact)."""
    return np.asarray(k, dtype=np.int64).astype(np.float64) * np.asarray(step, dtype=np.float64)


def snap(waypoints, scenario, margin_bits: int = MARGIN_BITS):
    """``waypoints`` moved to ``scenario``'s grid of margin ``2**-margin_bits`` (float64 ``[T, m]``),
    or unchanged when :func:`on_grid` says they cannot be (wrong shape, NaN or inf): the validator
    rejects those as they are."""
    step = grid_step(scenario, margin_bits)
    if waypoints is None or not on_grid(waypoints, step):
        return waypoints
    return from_indices(grid_indices(waypoints, step, scenario.bounds), step)
