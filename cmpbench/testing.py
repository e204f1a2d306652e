"""Conformance kits for third-party scenarios and planners (like scikit-learn's estimator checks).

``check_scenario(scenario)`` and ``check_planner(planner, scenario)`` run every check and raise
one :class:`ConformanceError` listing *all* failures, each with what was expected and how to
fix it, so an adapter's author sees the whole list before running a benchmark. On the command
line, ``cmpbench check planner ID --scenario S`` and ``cmpbench check scenario S`` print one line
per check and exit with 1 when one fails::

    from cmpbench.testing import check_planner
    check_planner("my-planner", "sphere-v1")

The planner kit runs the planner as a benchmark does (:mod:`cmpbench.planner_checks`): in a
worker process under the runner's hard timeout, every path judged by the validator, and beside
``cbirrt`` on the same queries.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import torch

from cmpbench.registry import make_scenario
from cmpbench.scenario import Scenario
from cmpbench.validator import check_query


class ConformanceError(AssertionError):
    """One or more conformance checks failed; the message lists each with a fix."""


@dataclasses.dataclass(frozen=True)
class CheckResult:
    """One check of a kit: its name and, when it failed, why (what was expected, how to fix it)."""
    name: str
    problem: str | None = None
    note: str = ""           # a remark on a passed check (what it could not compare, say)

    def line(self) -> str:
        if self.problem:
            return f"  FAIL  {self.name}: {self.problem}"
        return f"  ok    {self.name}" + (f" ({self.note})" if self.note else "")


def run_checks(checks: list[tuple[str, Callable[[], str | None]]]) -> list[CheckResult]:
    """Run every check (each returns a note or None, or raises with what is wrong), collecting
    all failures rather than stopping at the first."""
    results = []
    for name, check in checks:
        try:
            results.append(CheckResult(name, note=check() or ""))
        except Exception as err:  # every failure is collected, not just the first
            problem = str(err) if isinstance(err, AssertionError) and str(err) else f"{type(err).__name__}: {err}"
            results.append(CheckResult(name, problem.replace("\n", " ")))
    return results


def raise_on_failure(subject: str, results: list[CheckResult]) -> None:
    """The Python API's verdict: a :class:`ConformanceError` listing every failure, else one
    line saying what passed (a silent pass reads like nothing ran)."""
    failures = [r for r in results if r.problem]
    if failures:
        raise ConformanceError(f"{subject} fails {len(failures)} of {len(results)} checks:\n"
                               + "\n".join(f"  - {r.name}: {r.problem}" for r in failures))
    print(f"{subject} passes all {len(results)} checks: {', '.join(r.name for r in results)}")


def finite_difference_jacobian(scenario: Scenario, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite differences of ``scenario.constraint``: ``[k, m]`` for ``[m]``, ``[N, k, m]``
    for ``[N, m]`` — the reference every constraint Jacobian is checked against."""
    q = np.asarray(q, dtype=np.float64)
    return np.stack([(np.asarray(scenario.constraint(q + h * e)) - np.asarray(scenario.constraint(q - h * e))) / (2 * h)
                     for e in np.eye(scenario.dim)], axis=-1)


def dense_segments_free(scenario: Scenario, a: np.ndarray, b: np.ndarray, step: float = 1e-4) -> np.ndarray:
    """``[S]`` bool: segments ``a[s] → b[s]`` whose states every ``step`` (batched over all
    segments) are all valid and within the tolerance of the manifold. The reference a certified
    segment check is tested against: a segment it certifies and this rejects is a false accept."""
    k = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int))
    seg = np.repeat(np.arange(len(a)), k + 1)
    t = np.concatenate([np.arange(n + 1) / n for n in k])
    q = a[seg] + t[:, None] * (b[seg] - a[seg])
    ok = scenario.is_valid(q) & (scenario.manifold_distance(q) <= scenario.tolerance)
    return np.bincount(seg, weights=~ok, minlength=len(a)) == 0


def _expect(cond: bool, msg: str) -> None:
    if not cond:
        raise AssertionError(msg)


# --------------------------------------------------------------------------- scenarios
def check_scenario(scenario: Scenario | str, *, n: int = 8, seed: int = 0) -> None:
    """Check a scenario against the interface of :class:`cmpbench.Scenario`."""
    sc = make_scenario(scenario) if isinstance(scenario, str) else scenario
    raise_on_failure(f"scenario {sc.id!r}", scenario_checks(sc, n=n, seed=seed))


def scenario_checks(sc: Scenario, *, n: int = 8, seed: int = 0) -> list[CheckResult]:
    """Every check of :func:`check_scenario`, run, one result each."""
    rng = np.random.default_rng(seed)
    state: dict = {}

    def declared():
        _expect(isinstance(sc.id, str) and sc.id, "set the class attribute `id`, e.g. 'my-scenario-v1'")
        _expect(isinstance(sc.capabilities, frozenset), "`capabilities` must be a frozenset of strings")
        _expect(np.shape(sc.bounds) == (sc.dim, 2) and np.all(sc.bounds[:, 0] < sc.bounds[:, 1]),
                f"`bounds` must be [dim={sc.dim}, 2] with lower < upper, got shape {np.shape(sc.bounds)}")
        for attr in ("tolerance", "resolution", "goal_radius"):
            _expect(float(getattr(sc, attr)) > 0, f"declare a positive `{attr}`")
        _expect(sc.constraint_dim >= 1, "`constraint_dim` (rows of F) must be ≥ 1")

    def capabilities_match_overrides():
        # Planners and the generic certifier read the tags, not the methods: an undeclared
        # "obstacles" would make them skip the scenario's collision test altogether.
        def overrides(name):
            return getattr(type(sc), name) is not getattr(Scenario, name)

        has_obstacles = overrides("collision_free") or overrides("clearance")
        _expect(has_obstacles == ("obstacles" in sc.capabilities),
                "add 'obstacles' to `capabilities` (it overrides collision_free or clearance)" if has_obstacles
                else "remove 'obstacles' from `capabilities` or override collision_free and clearance")
        _expect(overrides("project") == ("own_projection" in sc.capabilities),
                "add 'own_projection' to `capabilities` (it overrides project)" if overrides("project")
                else "remove 'own_projection' from `capabilities` or override project")
        if overrides("is_valid"):
            # A faster path to the same verdict is allowed (the arms answer in one compiled call);
            # another verdict is not: the judge and every planner read is_valid as exactly this.
            span = sc.bounds[:, 1] - sc.bounds[:, 0]
            q = rng.uniform(sc.bounds[:, 0] - 0.1 * span, sc.bounds[:, 1] + 0.1 * span, (64, sc.dim))
            q[: n] = sc.sample_on_manifold(n, rng)
            expected = sc.in_bounds(q)
            expected[expected] = sc.collision_free(q[expected])
            batched = np.asarray(sc.is_valid(q), dtype=bool)
            one_at_a_time = [bool(np.asarray(sc.is_valid(x[None]))[0]) for x in q]
            _expect(batched.tolist() == expected.tolist() == one_at_a_time,
                    "an overridden is_valid must equal in_bounds and collision_free, batched and one state "
                    "at a time (or override collision_free only)")

    def samples():
        q = sc.sample_on_manifold(n, rng)
        _expect(np.shape(q) == (n, sc.dim), f"sample_on_manifold(n) must return [n, {sc.dim}], got {np.shape(q)}")
        state["q"] = q = np.asarray(q, dtype=np.float64)
        d = sc.manifold_distance(q)
        _expect(np.all(d <= 1e-5), f"samples must lie on the manifold (d_M ≤ 1e-5); max d_M = {d.max():.3g}")
        _expect(sc.is_valid(q).all(), "samples must be valid: in bounds and collision-free (is_valid)")

    def distance_numpy_torch():
        q = state["q"] + 0.01 * rng.normal(size=state["q"].shape)
        d_np = sc.manifold_distance(q)
        _expect(d_np.shape == (n,), f"manifold_distance([N, m]) must return [N], got {d_np.shape}")
        qt = torch.tensor(q, dtype=torch.float64, requires_grad=True)
        d_t = sc.manifold_distance(qt)
        _expect(isinstance(d_t, torch.Tensor), "manifold_distance(torch tensor) must return a torch tensor")
        _expect(np.allclose(d_t.detach().numpy(), d_np, atol=1e-6),
                "manifold_distance must agree between numpy and torch inputs (to 1e-6)")
        d_t.sum().backward()
        _expect(qt.grad is not None and torch.isfinite(qt.grad).all(),
                "manifold_distance_torch must be differentiable with finite gradients")

    def constraint_rows():
        q = state["q"]
        k, m = sc.constraint_dim, sc.dim
        f1, j1 = np.asarray(sc.constraint(q[0])), np.asarray(sc.constraint_jacobian(q[0]))
        _expect(f1.shape == (k,), f"constraint([m]) must return [k={k}], got {f1.shape}")
        _expect(j1.shape == (k, m), f"constraint_jacobian([m]) must return [{k}, {m}], got {j1.shape}")
        fn, jn = np.asarray(sc.constraint(q)), np.asarray(sc.constraint_jacobian(q))
        _expect(fn.shape == (n, k) and jn.shape == (n, k, m), f"batched constraint/jacobian must return "
                f"[N, {k}] and [N, {k}, {m}], got {fn.shape} and {jn.shape}")
        _expect(np.abs(fn).max() < 1e-4, f"F(q) must vanish on manifold samples; max |F| = {np.abs(fn).max():.3g}")

    def jacobian_matches_finite_differences():
        for q in state["q"][:3]:
            jac = np.asarray(sc.constraint_jacobian(q))
            fd = finite_difference_jacobian(sc, q)
            err = np.abs(jac - fd).max()
            _expect(err < 1e-4 * max(1.0, np.abs(fd).max()), f"constraint_jacobian differs from central "
                    f"finite differences by {err:.3g}; check its rows and column order")

    def projection():
        for q in state["q"][:4]:
            p, ok = sc.project(q + 0.5 * sc.tolerance * rng.normal(size=sc.dim) / np.sqrt(sc.dim))
            _expect(bool(ok), "project() failed on a point near the manifold")
            d = float(sc.manifold_distance(np.asarray(p)[None])[0])
            _expect(d < 1e-3 * sc.tolerance + 1e-9, f"project() result has d_M = {d:.3g}; it must land on the manifold")

    def clearance():
        q = np.concatenate([state["q"], sc.bounds[:, 0] + rng.random((64, sc.dim)) * np.ptp(sc.bounds, axis=1)])
        c = sc.clearance(torch.tensor(q, dtype=torch.float64))
        _expect(isinstance(c, torch.Tensor) and c.shape == (len(q),), "clearance([N, m] tensor) must return a [N] tensor")
        free = sc.collision_free(q)
        bad = (c.numpy() > 0) & ~free
        _expect(not bad.any(), f"clearance() reports {int(bad.sum())} colliding configurations as free; "
                "it must be conservative (≤ 0 wherever collision_free is False)")

    def certified_segments():
        # Known free: a short on-manifold step from each sample (the chord of a step of a tenth
        # of the resolution stays far inside the tolerance). Known blocked: a segment from the
        # sample along the constraint normal whose midpoint lies 10 tolerances off the manifold.
        free_a, free_b, blocked_a, blocked_b = [], [], [], []
        for q in state["q"][:4]:
            jac = np.atleast_2d(sc.constraint_jacobian(q))
            step = rng.normal(size=sc.dim)
            step = sc.tangent_projection(q, step)[0]
            b, ok = sc.project(q + 0.1 * sc.resolution * step / max(np.linalg.norm(step), 1e-12))
            if ok and sc.is_valid(np.asarray(b)[None])[0]:
                free_a.append(q)
                free_b.append(np.asarray(b, dtype=np.float64))
            normal = jac.T @ rng.normal(size=len(jac))
            normal /= max(np.linalg.norm(normal), 1e-12)
            for scale in (20, 40, 80, 160):
                end = q + scale * sc.tolerance * normal
                if float(sc.manifold_distance((q + end)[None] / 2)[0]) > 10 * sc.tolerance:
                    blocked_a.append(q)
                    blocked_b.append(end)
                    break
        _expect(free_a, "no valid on-manifold step could be built from the samples: check project() and is_valid()")
        reasons = sc.certify_segments(np.array(free_a), np.array(free_b))
        _expect(len(reasons) == len(free_a), f"certify_segments(a [S, m], b [S, m]) must return S reasons, "
                f"got {len(reasons)} for S = {len(free_a)}")
        refused = [r for r in reasons if r]
        _expect(not refused, f"certify_segments refuses {len(refused)} of {len(free_a)} short on-manifold "
                f"segments between valid samples (first: {refused[:1]}); it must certify free segments")
        _expect(blocked_b, "the constraint normal never leads 10 tolerances off the manifold: check "
                "constraint_jacobian() and manifold_distance()")
        blocked = sc.certify_segments(np.array(blocked_a), np.array(blocked_b))
        _expect(all(blocked), f"certify_segments accepts {sum(not r for r in blocked)} segments whose midpoint "
                "lies 10 tolerances off the manifold; it must bound d_M between its samples")

    def queries():
        qs = sc.queries("test")
        _expect(len(qs) > 0, "queries('test') is empty; commit a query file with a test split")
        ids = [q.id for q in qs]
        _expect(len(set(ids)) == len(ids), "query ids must be unique within a split")
        for q in qs:
            reason = check_query(sc, q)
            _expect(reason is None, f"test query {q.id}: {reason}")

    return run_checks([
        ("declared attributes", declared), ("declared capabilities", capabilities_match_overrides),
        ("on-manifold samples", samples),
        ("manifold distance numpy/torch", distance_numpy_torch), ("constraint shapes", constraint_rows),
        ("Jacobian vs finite differences", jacobian_matches_finite_differences), ("projection", projection),
        ("conservative clearance", clearance), ("certified segments", certified_segments),
        ("frozen test queries", queries)])


# ---------------------------------------------------------------------------- planners
def check_planner(planner, scenario: Scenario | str = "sphere-v1", *, n_queries: int = 2, budget_s: float = 5.0,
                  deterministic: bool = True, seed: int = 0, reference: str | None = "cbirrt") -> None:
    """Check a planner (a registered id or an instance) on ``n_queries`` of ``scenario``'s test
    queries (:func:`cmpbench.planner_checks.planner_checks`)."""
    from cmpbench.planner_checks import planner_checks, subject

    results = planner_checks(planner, scenario, n_queries=n_queries, budget_s=budget_s, deterministic=deterministic,
                             seed=seed, reference=reference)
    raise_on_failure(subject(planner, scenario), results)
