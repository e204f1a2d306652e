"""Task constraints of an arm: what the tool frames (the kinematics' *tips*) must satisfy.

A :class:`TaskConstraint` is everything the scenario, the planners and the motion certifier need
of one constraint, in one place:

* ``F(q)`` and ``∂F/∂q`` (``rows`` rows) and the Newton projection onto ``F = 0``, compiled
  (numba), because sampling planners call them one state at a time, hundreds of thousands of
  times per query; ``F`` may have spurious roots (an upside-down cup), so the kernels also say
  whether a root is a true one;
* ``d_M`` from the tip frames, in numpy (the judge) and torch (differentiable, the fields);
* :meth:`~TaskConstraint.certified_distance`: ``d_M`` or a cheaper upper bound where that already
  proves the tolerance, and :meth:`~TaskConstraint.motion_bound`: how much ``d_M`` can change
  along a joint-space piece given how far each tip moves and turns (its Lipschitz bound in the
  pose metric), which the motion certifier integrates.

A constraint reads any number of tips (``tips``: link names), so a closed chain of two arms is a
constraint on two tool frames of a kinematic tree. Each constraint module defines its compiled
residual and binds the drivers below to it with a few lines of its own: numba caches a function,
not a function passed as a value, so a driver that took the residual as an argument would be
compiled again in every process (tens of seconds).
"""
from __future__ import annotations

import abc
import functools
import math

import numba
import numpy as np
import torch


@numba.njit(cache=True)
def newton_step(q, f, jac, lo, hi):
    """One Gauss-Newton step ``q ← clamp(q − Jᵀ (J Jᵀ + 1e-12 I)⁻¹ F)`` in place (Cholesky: the
    system is symmetric positive definite; no allocation beyond the tiny ``k × k`` one)."""
    k, n = jac.shape
    a, y = np.empty((k, k)), np.empty(k)
    for r in range(k):
        for c in range(r + 1):
            a[r, c] = jac[r] @ jac[c] + (1e-12 if r == c else 0.0)
    for j in range(k):
        d = a[j, j]
        for m in range(j):
            d -= a[j, m] * a[j, m]
        a[j, j] = math.sqrt(d)
        for r in range(j + 1, k):
            v = a[r, j]
            for m in range(j):
                v -= a[r, m] * a[j, m]
            a[r, j] = v / a[j, j]
    for r in range(k):           # L z = F
        v = f[r]
        for m in range(r):
            v -= a[r, m] * y[m]
        y[r] = v / a[r, r]
    for r in range(k - 1, -1, -1):   # Lᵀ y = z
        v = y[r]
        for m in range(r + 1, k):
            v -= a[m, r] * y[m]
        y[r] = v / a[r, r]
    for i in range(n):
        step = 0.0
        for r in range(k):
            step += jac[r, i] * y[r]
        q[i] = min(max(q[i] - step, lo[i]), hi[i])


def _one_state(q) -> bool:
    return isinstance(q, np.ndarray) and q.ndim == 1 and q.dtype == np.float64 and q.flags.c_contiguous


class TaskConstraint(abc.ABC):
    """A constraint on the tip frames ``tips`` of an arm's kinematics, bound to them by
    :meth:`bind`. Subclasses give ``rows``, ``params`` (the compiled kernels' parameters) and
    their module's kernels as ``_one``, ``_batch`` and ``_project``, each taking
    ``(params, kinematics.packed, ...)``."""

    rows: int
    tips: tuple[str, ...]
    params: np.ndarray

    def bind(self, kin, bounds: np.ndarray) -> None:
        """Attach the kinematics (whose tips are :attr:`tips`) and joint limits, and load (or,
        on the first run, compile) every kernel now, outside any timed solve."""
        self.kin = kin
        args = (self.params, kin.packed)
        self._args = args
        self._one_call = functools.partial(type(self)._one, *args)   # per-state calls: no argument rebuilding
        self._lo, self._hi = (np.ascontiguousarray(bounds[:, i], dtype=np.float64) for i in (0, 1))
        q = (self._lo + self._hi) / 2
        self.batch(np.stack([q, q]), True)
        # numba specialises on the read-only flag too, and OMPL hands its states over as
        # read-only views: warm both variants, or the first OMPL query compiles inside solve.
        frozen = q.copy()
        frozen.flags.writeable = False
        for state in (q, frozen):
            self.one(state, True)
            self.one(state, False)
            self.project(state, 1e-9, 2)

    # ------------------------------------------------------------------ compiled
    def one(self, q: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        """``F [k]`` and ``∂F/∂q [k, J]`` (zeros unless ``with_jacobian``) at one state."""
        return self._one_call(q, self.rows, with_jacobian)

    def batch(self, qs: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        """``F [N, k]`` and ``∂F/∂q [N, k, J]`` (zeros unless ``with_jacobian``)."""
        return type(self)._batch(*self._args, np.ascontiguousarray(qs, dtype=np.float64), self.rows, with_jacobian)

    def project(self, q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, bool]:
        """Gauss-Newton on ``F`` with the iterate clamped to the joint limits; succeeds when
        ``‖F‖ < tol`` at a true root."""
        out, ok = type(self)._project(*self._args, np.asarray(q, dtype=np.float64), self._lo, self._hi, self.rows,
                                      float(tol), int(max_iter))
        return out, bool(ok)

    def residual(self, q: np.ndarray) -> np.ndarray:
        """``F`` for ``[J]`` (→ ``[k]``) or ``[N, J]`` (→ ``[N, k]``)."""
        if _one_state(q):   # a sampler's per-state call: no batch bookkeeping
            return self.one(q, False)[0]
        return self.batch(np.atleast_2d(q), False)[0].reshape(np.shape(q)[:-1] + (self.rows,))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``∂F/∂q`` for ``[J]`` (→ ``[k, J]``) or ``[N, J]`` (→ ``[N, k, J]``)."""
        if _one_state(q):
            return self.one(q, True)[1]
        jac = self.batch(np.atleast_2d(q), True)[1]
        return jac[0] if np.ndim(q) == 1 else jac

    # ------------------------------------------------------------------ distance
    @abc.abstractmethod
    def distance(self, tips: np.ndarray) -> np.ndarray:
        """``d_M [N]`` from the tip frames ``[N, T, 4, 4]``."""

    @abc.abstractmethod
    def distance_torch(self, tips: torch.Tensor) -> torch.Tensor:
        """``d_M [N]`` from the tip frames (torch), differentiable in them."""

    def certified_distance(self, tips: np.ndarray, f: np.ndarray, tolerance: float) -> np.ndarray:
        """``d_M``, or an upper bound of it where that proves ``tolerance`` (``f``: ``F`` at the
        same states); the default is ``d_M`` itself."""
        return self.distance(tips)

    @abc.abstractmethod
    def motion_bound(self, turn: np.ndarray, move: np.ndarray) -> np.ndarray:
        """``[P]``: how much ``d_M`` can change along a piece on which tip ``t`` turns by at most
        ``turn[:, t]`` rad and its origin moves by at most ``move[:, t]`` m (``[P, T]`` each)."""
