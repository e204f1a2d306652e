"""The scenario interface.

A scenario is a box-bounded configuration space ``Q ⊂ R^m``, a constraint manifold ``M`` given
both as a distance ``d_M(q)`` and as implicit rows ``F(q) = 0`` with their Jacobian, obstacles,
and frozen queries. Everything that takes configurations is batched: arrays ``[N, m]``.

Subclasses implement the abstract members; the base class supplies what can be derived from
them once for everyone (numpy/torch dispatch of ``d_M``, Newton projection, tangent projection,
frozen query loading with a sha256 check, a default 3-D render for point scenarios).
"""
from __future__ import annotations

import abc
import hashlib
import inspect
import json
from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from cmpbench.types import CmpbenchError, Query

SPLITS = ("test", "train", "warmup", "hard")


class Scenario(abc.ABC):
    id: ClassVar[str]
    #: Feature tags planners can require or use, e.g. ``{"implicit_constraint", "mesh_surface"}``;
    #: planners and the base class test the tags, never attributes or overridden methods, so a
    #: scenario with a feature must declare it:
    #:
    #: - ``"obstacles"``: it has obstacles, so it overrides ``collision_free`` and ``clearance``
    #:   (without the tag both are taken to be trivially free and are not called);
    #: - ``"own_projection"``: ``project`` is its own (a closed form, or a Newton loop that knows
    #:   the manifold), which planners may prefer to a generic Newton loop on ``F``;
    #: - ``"mesh_surface"``: the manifold is a triangle mesh exposed as ``vertices`` ``[V, 3]``
    #:   and ``faces`` ``[F, 3]``;
    #: - ``"staged"``: a union of manifolds planned as a sequence: the scenario then has
    #:   ``stages`` (pieces with their own ``constraint``/``constraint_jacobian``/``project``),
    #:   ``stage_index(q)`` ``[N]`` and ``sample_transition(i, n, rng)`` (points where stage ``i``
    #:   meets ``i + 1``).
    #:
    #: ``is_valid`` is bounds and ``collision_free``; scenarios override ``collision_free``, not it.
    capabilities: ClassVar[frozenset[str]] = frozenset({"implicit_constraint"})
    #: sha256 of the committed query file; a mismatch at load is an error, never a silent change.
    query_sha256: ClassVar[str | None] = None

    dim: int                 # m
    constraint_dim: int      # k, rows of F
    bounds: np.ndarray       # [m, 2] lower/upper
    tolerance: float         # δ: max d_M along a densified path for success
    resolution: float        # C-space step of the validator's densification
    goal_radius: float       # endpoints must be this close (C-space norm) to the query's

    # ----------------------------------------------------------------- manifold distance
    @abc.abstractmethod
    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        """``d_M(q) ≥ 0`` for ``q`` of shape ``[N, m]``, differentiable in ``q``."""

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        """Override where a faster non-differentiable path exists (the validator uses this)."""
        with torch.no_grad():
            return self.manifold_distance_torch(torch.as_tensor(q, dtype=torch.float64)).numpy()

    def manifold_distance(self, q):
        """``d_M`` for numpy (→ numpy) or torch (→ torch, differentiable) input ``[N, m]``."""
        if isinstance(q, torch.Tensor):
            return self.manifold_distance_torch(q)
        q = as_batch(q, self.dim)
        return np.asarray(self.manifold_distance_numpy(q), dtype=np.float64)

    # ---------------------------------------------------------------- implicit constraint
    @abc.abstractmethod
    def constraint(self, q: np.ndarray) -> np.ndarray:
        """``F(q)``: shape ``[k]`` for ``q`` of shape ``[m]``, ``[N, k]`` for ``[N, m]``."""

    @abc.abstractmethod
    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``∂F/∂q``: ``[k, m]`` for ``[m]``, ``[N, k, m]`` for ``[N, m]``."""

    def project(self, q: np.ndarray, *, tol: float | None = None, max_iter: int = 50) -> tuple[np.ndarray, bool]:
        """Gauss-Newton projection of one state onto ``F = 0`` (what OMPL's projected space
        does). Returns the state and whether ``‖F‖`` fell below ``tol``. Override with a
        closed form where one exists."""
        tol = self.tolerance * 1e-3 if tol is None else tol
        q = np.array(q, dtype=np.float64)
        for _ in range(max_iter):
            f = np.atleast_1d(self.constraint(q))
            if np.linalg.norm(f) < tol:
                return q, True
            jac = np.atleast_2d(self.constraint_jacobian(q))
            q = q - np.linalg.lstsq(jac, f, rcond=None)[0]
        return q, bool(np.linalg.norm(np.atleast_1d(self.constraint(q))) < tol)

    def tangent_projection(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Remove from ``v`` its part along the constraint normals at ``q``: ``(I − J⁺J) v``,
        batched over ``[N, m]``."""
        q, v = as_batch(q, self.dim), as_batch(v, self.dim)
        jac = self.constraint_jacobian(q).reshape(len(q), -1, self.dim)
        normal_part = np.linalg.pinv(jac) @ (jac @ v[:, :, None])
        return v - normal_part[:, :, 0]

    # ------------------------------------------------------------------ obstacles/validity
    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """Signed obstacle clearance ``d_c(q)`` (> 0 free), batched torch; may be conservative.
        Scenarios without obstacles report +inf."""
        return torch.full(q.shape[:1], float("inf"), dtype=q.dtype, device=q.device)

    def in_bounds(self, q: np.ndarray) -> np.ndarray:
        q = as_batch(q, self.dim)
        return np.all((q >= self.bounds[:, 0]) & (q <= self.bounds[:, 1]), axis=1)

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        """Exact collision check ``[N] bool``; scenarios with obstacles override."""
        return np.ones(len(as_batch(q, self.dim)), dtype=bool)

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """Bounds and collisions (not the manifold), ``[N] bool``: what the validator checks."""
        q = as_batch(q, self.dim)
        ok = self.in_bounds(q)
        if ok.any():
            ok[ok] = self.collision_free(q[ok])
        return ok

    #: A Lipschitz constant of ``d_M`` in the Euclidean C-space norm. Declaring it opts a point
    #: scenario (C-space = workspace, ``clearance`` a lower bound on the Euclidean distance to the
    #: obstacles) into the generic certified segment check; None: override ``certify_segments``.
    manifold_lipschitz: ClassVar[float | None] = None

    def certify_segments(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """Certify the straight segments ``a[s] → b[s]`` (``[S, m]`` each): ``''`` where the
        whole segment is proven in bounds, collision-free and within ``tolerance`` of the
        manifold, else why not (the first invalid state found on it, or that it could not be
        certified within the subdivision cap). The validator judges every path with this.

        This generic version bisects adaptively (:mod:`cmpbench.certify`): ``d_M`` is bounded
        between samples by ``manifold_lipschitz``, obstacles are excluded by the free balls of
        ``clearance``. A scenario that declares no Lipschitz constant cannot certify: every
        segment is refused with that reason."""
        from cmpbench.certify import certify_point_segments

        a, b = as_batch(a, self.dim), as_batch(b, self.dim)
        if self.manifold_lipschitz is None:
            return [f"{self.id} cannot certify segments (it declares no manifold_lipschitz and no "
                    "certify_segments)"] * len(a)
        has_obstacles = "obstacles" in self.capabilities
        return certify_point_segments(self, a, b, lipschitz=self.manifold_lipschitz,
                                      free_radius=self.clearance_numpy if has_obstacles else None)

    def clearance_numpy(self, q: np.ndarray) -> np.ndarray:
        """:meth:`clearance` for numpy ``[N, m]`` (override where a faster path exists)."""
        with torch.no_grad():
            return self.clearance(torch.as_tensor(as_batch(q, self.dim), dtype=torch.float64)).numpy()

    def obstacle_distance(self, q: np.ndarray, cap: float) -> np.ndarray:
        """Signed distance to the obstacles ``[N]`` (> 0 free, < 0 inside), capped at ``cap``:
        the ``d_c`` of the field planners' speed labels, which only need it up to their margin.
        Here :meth:`clearance` (exact on the point scenarios); scenarios whose clearance is a
        conservative bound override it with an exact distance."""
        return np.minimum(self.clearance_numpy(q), cap)

    def certify_segment(self, a: np.ndarray, b: np.ndarray) -> tuple[bool, str]:
        """One segment ``a → b`` (``[m]`` each): ``(proven, why not)``."""
        reason = self.certify_segments(np.asarray(a, dtype=np.float64)[None], np.asarray(b, dtype=np.float64)[None])[0]
        return not reason, reason

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight C-space segment ``a → b`` (two states of shape ``[m]``) is proven
        to stay in bounds, collision-free and within ``tolerance`` of the manifold along its
        whole length (:meth:`certify_segments`). The validator judges every segment of a path
        this way; planners may use it for their own edge checks so that their paths pass.
        False also where the segment could not be certified."""
        return self.certify_segment(a, b)[0]

    @abc.abstractmethod
    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``[n, m]`` valid configurations on the manifold (``d_M ≈ 0``)."""

    # ------------------------------------------------------- hard split and reference lengths
    #: Queries in the ``hard`` split (``scenarios/docs/hard-splits.md``): ≥ 25 on the paper's
    #: scenarios, ≥ 10 where a query is expensive to plan.
    hard_count: ClassVar[int] = 50
    #: Least C-space distance between the endpoints of a candidate of the default stream.
    hard_min_separation: ClassVar[float] = 0.0

    def hard_candidates(self, rng: np.random.Generator) -> Iterator[tuple[np.ndarray, np.ndarray, dict]]:
        """The candidate pairs ``(start, goal, meta)`` the ``hard`` split keeps the first hard
        ones of (:func:`cmpbench.scenarios.hard_splits.hard_queries`), drawn from ``rng``. The
        default draws independent on-manifold pairs at least ``hard_min_separation`` apart, as
        :func:`cmpbench.queries.random_pairs` does; override to draw them as the other splits do."""
        from cmpbench.scenarios.hard_splits import random_candidates

        return random_candidates(self, rng, self.hard_min_separation)

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the pair is hard, by a rule on the geometry alone (no planner is consulted).
        The default is the *projected chord fails* rule
        (:func:`cmpbench.scenarios.hard_splits.projected_chord_fails`): the straight chord, each
        sample projected with :meth:`project`, is not a valid path."""
        from cmpbench.scenarios.hard_splits import projected_chord_fails

        return projected_chord_fails(self, start, goal)

    def reference_method(self) -> dict | None:
        """How :meth:`reference_length` is computed and how accurate it is (``{"method",
        "accuracy", ...}``, written into ``references/<id>.json``); None: no reference exists."""
        return None

    def reference_length(self, start: np.ndarray, goal: np.ndarray) -> float | None:
        """The length of the shortest valid on-manifold path ``start → goal`` where an exact or
        certified value is known (the report's optimality ratio); None (the default): none is."""
        return None

    # -------------------------------------------------------------------------- queries
    @property
    def query_file(self) -> Path:
        """The frozen query file ``queries/<id>.json``: the first found beside the module that
        defines the scenario (or a scenario class it derives from) or in a package folder above
        it, so a scenario package ships its own queries (``my_package/queries/my-scenario-v1.json``).
        Where none exists yet (``cmpbench queries ID --write``) it goes beside the module.
        Override to put it elsewhere."""
        classes = [c for c in type(self).__mro__ if issubclass(c, Scenario) and c is not Scenario]
        for cls in classes:
            folder = Path(inspect.getfile(cls)).resolve().parent
            while True:
                candidate = folder / "queries" / f"{self.id}.json"
                if candidate.exists():
                    return candidate
                if not (folder / "__init__.py").exists():
                    break
                folder = folder.parent
        return Path(inspect.getfile(type(self))).resolve().parent / "queries" / f"{self.id}.json"

    def generate_queries(self) -> dict:
        """Rebuild the query file's content deterministically from its seed (for the
        reproducibility test and for ``cmpbench queries --regenerate``)."""
        raise NotImplementedError(f"{self.id} has no query generator")

    def queries(self, split: str = "test") -> list[Query]:
        if split not in SPLITS:
            raise CmpbenchError(f"unknown query split {split!r}; use one of {', '.join(SPLITS)}")
        data = load_query_file(self.query_file, self.query_sha256)
        return [Query(id=r["id"], start=np.asarray(r["start"], float), goal=np.asarray(r["goal"], float),
                      split=split, meta=r.get("meta", {})) for r in data["splits"].get(split, [])]

    # -------------------------------------------------------------------------- render
    def render(self, paths: list[np.ndarray], file: str | Path, *, title: str | None = None,
               labels: list[str] | None = None) -> None:
        """A picture of the scenario with ``paths`` (one ``labels`` entry each, for a legend).
        The default is a matplotlib 3-D picture of manifold samples (point scenarios)."""
        from cmpbench.report.figures import render_point_scenario

        render_point_scenario(self, paths, file, title=title, labels=labels)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.id}>"


def as_batch(q, dim: int) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != dim:
        raise CmpbenchError(f"expected configurations of shape [N, {dim}], got {list(q.shape)}")
    return q


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def dump_queries(content: dict) -> bytes:
    """Canonical bytes of a query file, so that regenerating it reproduces it exactly."""
    return (json.dumps(content, indent=1, sort_keys=True) + "\n").encode()


def load_query_file(path: Path, sha256: str | None) -> dict:
    if not path.exists():
        raise CmpbenchError(f"query file {path.name} is missing; regenerate it with "
                            f"`cmpbench queries {path.stem} --write`")
    digest = file_sha256(path)
    if sha256 is not None and digest != sha256:
        raise CmpbenchError(f"query file {path.name} has sha256 {digest[:12]}…, expected {sha256[:12]}…; "
                            "the frozen queries were changed: restore the file from git")
    return json.loads(path.read_text())
