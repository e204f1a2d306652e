"""Task constraints of an arm: what the tool frames (the kinematics' *tips*) must satisfy.

A :class:`TaskConstraint` is everything the scenario, the planners and the motion certifier need
of one constraint, in one place:

* ``F(q)`` and ``∂F/∂q`` (``rows`` rows) and the Newton projection onto ``F = 0``, compiled
  (numba), because sampling planners call them one state at a time, hundreds of thousands of
  times per query; ``F`` may have spurious roots (an upside-down cup), so the kernels also say
  whether a root is a true one;
* ``d_M`` from the tip frames, compiled (the judge) and in torch (differentiable, the fields);
* the certified ``d_M`` the motion certifier reads (compiled, one state at a time: ``d_M``, or a
  cheaper upper bound where that already proves the tolerance), and
  :meth:`~TaskConstraint.motion_bound`: how much ``d_M`` can change along a joint-space piece given
  how far each tip moves and turns (its Lipschitz bound in the pose metric), which the motion
  certifier integrates.

A constraint reads any number of tips (``tips``: link names), so a closed chain of two arms is a
constraint on two tool frames of a kinematic tree. Each constraint module defines its compiled
residual (``_rows``) and certified distance (``_distance``); the drivers that call them (one state,
a batch, the projection) are written once, in :mod:`cmpbench.scenarios.arm.task_kernels`, behind a
switch on the constraint's ``kind``.
"""
from __future__ import annotations

import abc
import functools

import numpy as np
import torch


#: The constraint kinds the compiled drivers switch on (:mod:`cmpbench.scenarios.arm.task_kernels`).
UPRIGHT_AXIS, POSE_ON_ARC, RELATIVE_POSE = 0, 1, 2
KINDS = {"UprightAxis": UPRIGHT_AXIS, "PoseOnArc": POSE_ON_ARC, "RelativePose": RELATIVE_POSE}


def _one_state(q) -> bool:
    return isinstance(q, np.ndarray) and q.ndim == 1 and q.dtype == np.float64 and q.flags.c_contiguous


class TaskConstraint(abc.ABC):
    """A constraint on the tip frames ``tips`` of an arm's kinematics, bound to them by
    :meth:`bind`. Subclasses give ``rows``, ``kind`` (:data:`KINDS`), ``params`` (their compiled
    kernels' parameters) and :attr:`motion_coefficients`."""

    rows: int
    kind: int
    tips: tuple[str, ...]
    params: np.ndarray

    def bind(self, kin, bounds: np.ndarray) -> None:
        """Attach the kinematics (whose tips are :attr:`tips`) and joint limits, and load (or,
        on the first run, compile) every kernel now, outside any timed solve."""
        from cmpbench.scenarios.arm import task_kernels

        self.kin, self._kernels = kin, task_kernels
        self._args = (self.kind, self.params, kin.packed)
        self._one_call = functools.partial(task_kernels.one, *self._args)   # per-state calls: no argument rebuilding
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
        # and the in-place callbacks OMPL's arrays meet: F into a vector, ∂F/∂q into a column-major
        # matrix (Eigen's), the projection into the state
        f, jac = np.empty(self.rows), np.asfortranarray(np.empty((self.rows, len(q))))
        task_kernels.rows(*self._args, frozen, f, jac, True)
        task_kernels.rows(*self._args, frozen, f, np.empty((self.rows, len(q))), False)
        task_kernels.project_into(*self._args, q.copy(), self._lo, self._hi, self.rows, 1e-9, 2, f, np.empty((self.rows, len(q))))

    # ------------------------------------------------------------------ compiled
    def one(self, q: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        """``F [k]`` and ``∂F/∂q [k, J]`` (zeros unless ``with_jacobian``) at one state."""
        return self._one_call(q, self.rows, with_jacobian)

    def batch(self, qs: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        """``F [N, k]`` and ``∂F/∂q [N, k, J]`` (zeros unless ``with_jacobian``)."""
        return self._kernels.batch(*self._args, np.ascontiguousarray(qs, dtype=np.float64), self.rows, with_jacobian)

    def project(self, q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, bool]:
        """Gauss-Newton on ``F`` with the iterate clamped to the joint limits; succeeds when
        ``‖F‖ < tol`` at a true root."""
        out, ok = self._kernels.project(*self._args, np.asarray(q, dtype=np.float64), self._lo, self._hi, self.rows,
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
    def distance(self, tips: np.ndarray) -> np.ndarray:
        """``d_M [N]`` from the tip frames ``[N, T, 4, 4]`` (compiled: each constraint's ``_distance``)."""
        return self._kernels.distances(self.kind, self.params, np.ascontiguousarray(tips, dtype=np.float64))

    @abc.abstractmethod
    def distance_torch(self, tips: torch.Tensor) -> torch.Tensor:
        """``d_M [N]`` from the tip frames (torch), differentiable in them."""

    #: ``[2, 2T]``: the motion bound (:meth:`motion_bound`) is ``hypot(c₀ · x, c₁ · x)`` with
    #: ``x = (move₀ … move_{T−1}, turn₀ … turn_{T−1})``: every constraint here bounds the change
    #: of ``d_M`` by a norm of two non-negative combinations of how far the tips move and turn,
    #: which the compiled motion check evaluates as data.
    motion_coefficients: np.ndarray

    def motion_bound(self, turn: np.ndarray, move: np.ndarray) -> np.ndarray:
        """``[P]``: how much ``d_M`` can change along a piece on which tip ``t`` turns by at most
        ``turn[:, t]`` rad and its origin moves by at most ``move[:, t]`` m (``[P, T]`` each)."""
        x = np.concatenate([move, turn], axis=1)
        return np.hypot(x @ self.motion_coefficients[0], x @ self.motion_coefficients[1])
