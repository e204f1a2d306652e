"""``ompl-rrtconnect`` and ``ompl-prm``: OMPL's constrained planners on any scenario.

One generic adapter: the scenario's implicit rows ``F(q) = 0`` and their Jacobian become an
``ompl.base.Constraint``; the planner runs in one of OMPL's three constrained state spaces

* ``projected`` — Newton projection of every sample and every interpolation step (the
  C-NTFields paper's *CBiRRT* rows come from :mod:`cmpbench.planners.cbirrt`, which implements Berenson
  et al.'s planner; this space behaves differently, see that module);
* ``atlas`` — a lazily grown atlas of tangent-space charts (Jaillet & Porta);
* ``tangent-bundle`` — the same charts, with the projection deferred (Kim et al.).

Every parameter has OMPL 2.0.1's default (``delta`` and ``tolerance`` may be finer, see below)
and is only stored by ``__init__``, so a suite's parameter grid maps one-to-one onto keyword
arguments. ``lambda`` is spelled ``lambda_`` (a Python keyword). ``tolerance=None`` means
``min(1e-4, scenario.tolerance / 100)`` — OMPL's default, or less, because the validator
judges ``d_M ≤ scenario.tolerance`` on a path that it densifies *linearly* between our states,
and the chords must keep a margin for that.

**Projection.** With ``projection="scenario"`` (the default), when the scenario declares
``own_projection`` (a stage always has its own ``project``) — a closed form such as the
sphere's normalisation or the exact closest point on a mesh, or a Newton loop that knows the
manifold better (the arm's joint-limit clamping and rejection of spurious roots such as an
upside-down cup) — the constraint's ``project`` calls it instead of OMPL's Newton loop: one
Python call per projection instead of two (``F`` and ``J``) per Newton iteration. A scenario
without it (the base :meth:`cmpbench.scenario.Scenario.project`, a Python Gauss-Newton loop) is
projected by OMPL's native Newton loop, which is faster than calling ours;
``projection="ompl"`` forces that for every scenario.

**Sequenced manifolds** (``geometric-v1``): a scenario with the ``staged`` capability (its
``stages`` are surfaces with their own ``constraint``/``constraint_jacobian``, ``stage_index(q)``
and ``sample_transition(i, n, rng)`` give points where stage ``i`` meets ``i + 1``) is planned as a
*sequence of stage problems*, not on the union: the union is not a manifold (its Jacobian
jumps at the intersection circles, which breaks atlas charts and stalls Newton projection
there). From the stage of the start to the stage of the goal, each stage problem runs the
chosen planner on that stage's constraint from the current state to a goal region of
``n_transitions`` valid transition points (an ``ompl.base.GoalStates``, so the goal tree grows
from all of them and the planner picks the reachable one); the reached transition point starts
the next stage (:func:`cmpbench.planners.common.plan_stages`, which ``cbirrt`` shares). All
stages share the query's deadline.

**Time.** OMPL stops itself at ``budget.time_s`` minus a small margin
(:data:`TIME_MARGIN_S` plus 2 % of the budget) kept for path extraction; the harness's hard
timeout stays above that. OMPL checks that condition only between iterations, and one
extension of a few hundred slow projections (door-v1's take milliseconds each) overran a 10 s
budget by up to 19 s, so past the deadline the callbacks fail at once (validity false, ``F``
NaN, ``project`` false) and the iteration unwinds.

**Why projected is slower than atlas on the arms.** Not the callbacks: they are compiled, one
call each. On four cup-v1 test queries (``benchmarks/ompl_profile.py cup-v1 --space projected``
against ``--space atlas``) the projected space made 1.58 million projections, ~400 000 per
query (every ``delta`` step of every discrete geodesic, over RRT-Connect's default range of a
fifth of the joint box), where the atlas made 25 700 ``F`` evaluations in all; OMPL's own code
alone, without any callback, took 7.8 times as long as the atlas's whole solves. Closing that
gap takes fewer projections (a larger ``delta`` or a shorter ``range``): another configuration
of the planner, not a faster adapter.

**Range.** RRT-Connect's longest extension is OMPL's default (``range=0``: 20 % of the
ambient space's extent) unless given. ``range="rho_s"`` is what OMPL's constrained-planning
demos (``ConstrainedPlanningCommon.h``) give RRT-Connect on the atlas and tangent-bundle spaces:
the atlas's sampling radius ``ρ_s = ρ / (1 − exploration)^{1/k}`` (``k`` the manifold's
dimension), a fraction of a unit; the projected space keeps OMPL's default there. With the
default, one extension on a 60-dimensional chain may run 37 units of charts and projections.

**Output path and ``delta``.** ``PathGeometric.interpolate()`` on a constrained space returns
the discrete geodesics that OMPL's motion validator checked: states ``delta`` apart along the
manifold, each projected and validity-checked. Those states (``[T, m]``) are the waypoints.
The validator densifies them *linearly* at ``scenario.resolution`` and checks every chord, so a
``delta`` above the resolution lets a chord clip an obstacle corner that OMPL never checked
(OMPL's default 0.05 did so on 3 of sphere-v1's 30 queries, whose resolution is 0.01).
``delta=None`` therefore means ``min(0.05, scenario.resolution)``: OMPL's default, or the
validator's resolution where that is finer. The chords then also stay within ``κ·delta²/8``
of the manifold (curvature κ).

**Motion validator.** ``motion_validator="discrete"`` (the default) is OMPL's own check of a
motion on a constrained space: every state of its discrete geodesic is valid and the end is
reached. It checks states, not the straight segments between them that the validator certifies
(:meth:`cmpbench.scenario.Scenario.certify_segments`), and not the state the motion ends in
(RRT-Connect's start tree relies on the motion check for that), so a path can cut an obstacle's
corner between two states or end a motion in collision: ``invalid_path``.
``motion_validator="certified"`` accepts a motion only when OMPL's check passes *and* every
segment of its discrete geodesic, end included, is certified by the scenario's segment check;
the returned path is made of exactly the states so proven (:class:`_CertifiedMotionValidator`),
in every space. Certifying costs time (each motion's geodesic is computed twice and its
segments bisected), which the budget pays.

**Shortcutting.** ``shortcut=N`` shortens each stage problem's path by ``N`` constrained
shortcuts (:func:`cmpbench.planners._shortcut.shortcut`: the extension of Berenson et al.'s CBiRRT, steps
of ``delta``, edges proven by the scenario's segment check) within the same deadline; the
default 0 keeps the first solution, which is what the OMPL rows report. ``simplify`` is OMPL's
own simplifier instead.

**Seeds and memory.** ``ou.RNG.setSeed`` only seeds the generators created after it, so each
query seeds it from ``query.seed`` and then builds its spaces, charts, planner and samplers
from scratch (which also clears the atlas between queries). OMPL's callbacks hold only plain
data (bound methods of the scenario, arrays), never the space or the SimpleSetup: a callback
that captures those makes a reference cycle across the nanobind boundary that Python's
collector cannot see, and long benchmark loops leak (see ``benchmarks/ompl_memory.py``).
"""
from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from cmpbench.planner import Planner
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.planners.common import edges_free, path_length, plan_stages, projector

SPACES = ("projected", "atlas", "tangent-bundle")
PROJECTIONS = ("scenario", "ompl")
MOTION_VALIDATORS = ("discrete", "certified")
#: Seconds kept back from the query budget for path extraction (plus 2 % of the budget).
TIME_MARGIN_S = 0.05


class _RowsConstraint(ob.Constraint):
    """``F`` and ``∂F/∂q`` of a scenario or stage; OMPL projects with its Newton loop. A source
    with compiled callbacks that write into OMPL's arrays (an arm's ``rows_into``) is called
    through them: one compiled call per callback, as the chain's own kernels are.

    Past ``deadline[0]`` (a one-element list shared with the planner) ``F`` is NaN, which ends
    OMPL's Newton loop at once with a failed projection: OMPL checks its termination condition
    only between iterations, and one extension made of slow projections would otherwise
    overrun the budget."""

    def __init__(self, source: Any, ambient_dim: int, co_dim: int, tolerance: float, max_iterations: int,
                 deadline: list[float]) -> None:
        super().__init__(ambient_dim, co_dim, tolerance)
        self.setMaxIterations(max_iterations)
        if hasattr(source, "rows_into"):      # compiled callbacks that write into OMPL's arrays
            self._f, self._jac = source.rows_into()
        else:
            rows, jac = source.constraint, source.constraint_jacobian

            def function(x, out):
                out[:] = rows(x)

            def jacobian(x, out):
                out[:] = jac(x)
            self._f, self._jac = function, jacobian
        self._deadline = deadline
        self.calls = {"function": 0, "jacobian": 0, "project": 0}

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        if time.perf_counter() > self._deadline[0]:
            out[:] = np.nan
            return
        self.calls["function"] += 1
        self._f(x, out)

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        self.calls["jacobian"] += 1
        self._jac(x, out)


class _ClosedFormConstraint(_RowsConstraint):
    """Like :class:`_RowsConstraint`, but ``project`` is the source's own one (which fails
    past the deadline, for the same reason); compiled and in place where the source has that
    (an arm's ``projection_into``)."""

    def __init__(self, source: Any, ambient_dim: int, co_dim: int, tolerance: float, max_iterations: int,
                 deadline: list[float]) -> None:
        super().__init__(source, ambient_dim, co_dim, tolerance, max_iterations, deadline)
        if hasattr(source, "projection_into"):      # compiled, in place
            self._project = source.projection_into(tolerance, max_iterations)
        else:
            project = projector(source, tolerance, max_iterations)

            def into(x):
                q, ok = project(x)
                x[:] = q
                return ok
            self._project = into

    def project(self, x: np.ndarray) -> bool:
        if time.perf_counter() > self._deadline[0]:
            return False
        self.calls["project"] += 1
        return self._project(x)


def _has_own_project(source: Any) -> bool:
    """A scenario declares ``own_projection``; the stages of a ``staged`` scenario always have
    their own ``project`` (:class:`cmpbench.scenario.Scenario`)."""
    return "own_projection" in source.capabilities if isinstance(source, Scenario) else True


def _validity_checker(scenario: Scenario, deadline: list[float]):
    """``state → bool``, the scenario's ``is_valid`` for one state (bounds, then
    ``collision_free``), holding plain data only (a buffer, the bounds as floats, a bound
    method; never the space). It is OMPL's most frequent callback, so the bounds are checked on
    Python floats and ``collision_free`` is called only if the scenario declares ``obstacles``:
    numpy's per-call overhead on a [1, m] array is most of the cost (see
    ``benchmarks/ompl_profile.py``). Past ``deadline[0]`` every state is invalid: OMPL checks
    its termination condition only between iterations, and one extension of many slow checks
    (an arm's collision queries) would otherwise overrun the budget. A scenario with a compiled
    one-state check (an arm's ``valid_one``: bounds and collisions) gets the state's coordinates
    and nothing else."""
    buf = np.empty((1, scenario.dim))
    box = tuple((i, float(lo), float(hi)) for i, (lo, hi) in enumerate(scenario.bounds))
    collision_free = scenario.collision_free if "obstacles" in scenario.capabilities else None
    if hasattr(scenario, "valid_one"):       # bounds and collisions in one compiled call (an arm)
        one, valid, dims = buf[0], scenario.valid_one, range(scenario.dim)

        def compiled(state) -> bool:
            if time.perf_counter() > deadline[0]:
                return False
            for i in dims:
                one[i] = state[i]
            return valid(one)
        return compiled

    def check(state) -> bool:
        if time.perf_counter() > deadline[0]:
            return False
        for i, lo, hi in box:
            x = state[i]
            if not lo <= x <= hi:
                return False
            buf[0, i] = x
        return collision_free is None or bool(collision_free(buf)[0])
    return check


class _CertifiedMotionValidator(ob.MotionValidator):
    """OMPL's motion check, then the scenario's certified segment check on what the motion is.

    A motion ``s1 → s2`` on a constrained space is the discrete geodesic between them (states
    ``delta`` apart along the manifold), and the path OMPL returns is those states
    (``PathGeometric.interpolate``). The validator judges every straight segment between them
    with :meth:`cmpbench.scenario.Scenario.certify_segments`, so checking states alone lets a
    segment cut an obstacle corner between two of them. This validator accepts a motion only
    when the space's own validator does (``inner``: every geodesic state valid, ``s2`` reached)
    *and* every segment between consecutive geodesic states (``s1`` to ``s2``) is certified. It
    keeps the states it proved for each accepted motion (:meth:`proven_path` joins them), so the
    returned path is exactly what was proven, whatever a recomputed geodesic would give (an
    atlas grows charts between calls).

    It holds the space information (to build a motion's states); :meth:`release` drops it and
    the proven motions, which the planner calls when its problem is done: the space information
    holds this validator too, a reference cycle across the nanobind boundary that Python's
    collector cannot see."""

    def __init__(self, si, inner, scenario: Scenario, deadline: list[float]) -> None:
        super().__init__(si)
        self._si, self._inner, self._scenario, self._deadline = si, inner, scenario, deadline
        self._dim = scenario.dim
        self._proven: dict[bytes, np.ndarray] = {}
        self.calls = {"motions_certified": 0, "motions_refuted": 0, "certify_s": 0.0}

    def checkMotion(self, s1, s2) -> bool:
        if time.perf_counter() > self._deadline[0] or not self._inner.checkMotion(s1, s2):
            return False
        return self._certify(s1, s2) is not None

    def _states(self, states) -> np.ndarray:
        dim = self._dim
        return np.array([[s[i] for i in range(dim)] for s in states], dtype=np.float64)

    def _certify(self, s1, s2) -> np.ndarray | None:
        """The motion's states from ``s1`` up to (not including) ``s2`` if every segment from
        ``s1`` to ``s2`` is certified (then kept), else None."""
        motion = og.PathGeometric(self._si, s1, s2)
        motion.interpolate()
        states = self._states(motion.getStates())
        t0 = time.perf_counter()
        ok = edges_free(self._scenario, states, self._deadline[0])
        self.calls["certify_s"] += time.perf_counter() - t0
        self.calls["motions_certified" if ok else "motions_refuted"] += 1
        if not ok:
            return None
        self._proven[states[[0, -1]].tobytes()] = states[:-1]
        return states[:-1]

    def proven_path(self, solution) -> np.ndarray | None:
        """The states of ``solution`` (a path of accepted motions, before interpolation) joined
        by the states proven for each motion (``[T, m]``); a motion met in reverse (PRM's
        undirected roadmap) is the reverse of the proven one. A motion never checked (none
        should be) is certified now; None if it is refuted."""
        vertices = self._states(solution.getStates())
        states = solution.getStates()
        parts = []
        for k in range(len(vertices) - 1):
            a, b = vertices[k], vertices[k + 1]
            part = self._proven.get(np.stack([a, b]).tobytes())
            if part is None and (back := self._proven.get(np.stack([b, a]).tobytes())) is not None:
                part = np.concatenate([back, a[None]])[::-1][:-1]
            if part is None:
                part = self._certify(states[k], states[k + 1])
            if part is None:
                return None
            parts.append(part)
        return np.concatenate([*parts, vertices[-1:]])

    def release(self):
        """Drop the space information and the proven motions; returns the inner validator (to
        put back in place of this one)."""
        inner, self._si, self._inner = self._inner, None, None
        self._proven.clear()
        return inner


def _seed_ompl(seed: int) -> None:
    """Seed OMPL's generator of generator seeds (must be > 0). OMPL logs an error when it is
    reseeded after the first generator exists; that is expected here (every query builds new
    generators after this call), so the message is muted."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) % (2**31 - 2) + 1)
    ou.setLogLevel(level)


class _OMPLConstrainedPlanner(Planner):
    capabilities = frozenset({"implicit_constraint"})
    #: Most goal states one stage problem may hand to OMPL (see OMPLPRM).
    _max_goals: ClassVar[int | None] = None

    def __init__(self, *, space: str = "projected", delta: float | None = None, lambda_: float = 2.0,
                 tolerance: float | None = None, max_iterations: int = 50, range: float | str = 0.0,
                 epsilon: float = 0.05, rho: float = 0.25, exploration: float = 0.75,
                 alpha: float = math.pi / 8, max_charts: int = 200, separated: bool = True,
                 simplify: bool = False, n_transitions: int = 8, projection: str = "scenario",
                 shortcut: int = 0, motion_validator: str = "discrete") -> None:
        if space not in SPACES:
            raise CmpbenchError(f"unknown OMPL constrained space {space!r}; use one of {', '.join(SPACES)}")
        if projection not in PROJECTIONS:
            raise CmpbenchError(f"unknown projection {projection!r}; use one of {', '.join(PROJECTIONS)}")
        if motion_validator not in MOTION_VALIDATORS:
            raise CmpbenchError(f"unknown motion_validator {motion_validator!r}; use one of "
                                f"{', '.join(MOTION_VALIDATORS)}")
        if isinstance(range, str) and range != "rho_s":
            raise CmpbenchError(f"range {range!r}: give a number (0 for OMPL's default) or 'rho_s' (the atlas's "
                                "sampling radius, as OMPL's demos set for the atlas and tangent-bundle spaces)")
        self.space = space
        self.delta = delta                  # step of discrete geodesics; None: see module doc
        self.lambda_ = lambda_              # max ratio of geodesic to straight-line length
        self.tolerance = tolerance          # ‖F‖ accepted as on the manifold; None: see module doc
        self.max_iterations = max_iterations  # Newton iterations per projection
        self.range = range                  # RRT-Connect's max extension; 0 = OMPL's (20 % of the extent); "rho_s": the demos
        self.epsilon = epsilon              # atlas: max distance of a chart from the manifold
        self.rho = rho                      # atlas: chart radius
        self.exploration = exploration      # atlas: share of samples that grow the frontier
        self.alpha = alpha                  # atlas: max angle between a chart and the manifold
        self.max_charts = max_charts        # atlas: max new charts per extension
        self.separated = separated          # atlas: keep chart polytopes separated
        self.simplify = simplify            # shortcut the path with OMPL's simplifier (within budget)
        self.n_transitions = n_transitions  # sequenced manifolds: transition goals per stage
        self.projection = projection        # "scenario": its own project where it has one; "ompl": Newton
        self.shortcut = shortcut            # constrained shortcuts of the found path (cmpbench.planners._shortcut); 0: none
        self.motion_validator = motion_validator  # "discrete": OMPL's; "certified": also the scenario's segment check

    # ------------------------------------------------------------------------ setup
    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        ou.setLogLevel(ou.LOG_WARN)  # OMPL's Info/Debug lines would flood benchmark logs
        self._delta = self.delta if self.delta is not None else min(0.05, scenario.resolution)
        self._tol = self.tolerance if self.tolerance is not None else min(1e-4, scenario.tolerance / 100)
        self._deadline = [math.inf]  # shared with the callbacks; set per query
        self._checker = _validity_checker(scenario, self._deadline)
        self._staged = "staged" in scenario.capabilities

    # ------------------------------------------------------------------------ solve
    def solve(self, query: Query, budget: Budget) -> PlanResult:
        t0 = time.perf_counter()
        deadline = t0 + budget.time_s - TIME_MARGIN_S - 0.02 * budget.time_s
        _seed_ompl(query.seed)
        rng = np.random.default_rng(query.seed)
        extras: dict[str, Any] = {"space": self.space, "segments": []}

        def solve_piece(source, current, goals):
            path, info = self._plan(source, current, goals[: self._max_goals], deadline, budget.max_iterations)
            extras["segments"].append(info)
            if path is None:
                return None, f"OMPL {info['status']}"
            return (self._shortcut(source, path, rng, deadline, extras) if self.shortcut else path), ""

        pieces, failure = plan_stages(self.scenario, query.start, query.goal, rng, staged=self._staged,
                                      n_transitions=self.n_transitions, solve_piece=solve_piece)
        if failure:
            return PlanResult.failure(failure, **extras)
        pieces = [pieces[0][:1]] + [p[1:] for p in pieces]
        waypoints = np.concatenate(pieces)
        waypoints[-1] = query.goal
        # Atlas and tangent-bundle solutions can contain edges that no discrete geodesic joins
        # (a chart that reaches across a thin part, a lazily checked edge); interpolation then
        # leaves a jump. The validator judges it; the largest step helps to see why.
        extras["max_step"] = float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).max())
        return PlanResult(waypoints, True, extras)

    def _shortcut(self, source: Any, path: np.ndarray, rng: np.random.Generator, deadline: float,
                  extras: dict) -> np.ndarray:
        """``shortcut`` constrained shortcuts of one stage problem's path (steps of ``delta``,
        edges proven by the scenario's segment check), within the query's deadline."""
        from cmpbench.planners._shortcut import ConstrainedExtender, shortcut

        t0 = time.perf_counter()
        extender = ConstrainedExtender(self.scenario, projector(source, self._tol, self.max_iterations), self._delta)
        before = path_length(path)
        path, taken = shortcut(path, extender, rng, iterations=self.shortcut, deadline=deadline)
        extras["first_solution_length"] = extras.get("first_solution_length", 0.0) + before
        extras["shortcut_s"] = extras.get("shortcut_s", 0.0) + time.perf_counter() - t0
        extras["shortcuts"] = extras.get("shortcuts", 0) + taken
        return path

    def _range(self, css) -> float:
        """The planner's range: 0 (OMPL's default), a number, or the atlas's ``ρ_s`` where
        ``range="rho_s"`` (module doc; OMPL's default on the projected space, as the demos)."""
        if self.range != "rho_s":
            return float(self.range)
        return css.getRho_s() if self.space != "projected" else 0.0

    def _plan(self, source: Any, start: np.ndarray, goals: np.ndarray, deadline: float,
              max_iterations: int | None = None):
        """One OMPL problem on ``source``'s constraint: ``start`` to any of ``goals``. Returns the
        interpolated path ``[T, m]`` (or None) and a dict of what happened. ``max_iterations``
        (the budget's cap) also ends the search after that many evaluations of the termination
        condition, which the planners make once per iteration."""
        sc = self.scenario
        own = self.projection == "scenario" and _has_own_project(source)
        constraint_cls = _ClosedFormConstraint if own else _RowsConstraint
        co_dim = sc.constraint_dim if source is sc else len(np.atleast_1d(source.constraint(start)))
        constraint = constraint_cls(source, sc.dim, co_dim, self._tol, self.max_iterations, self._deadline)
        ambient = ob.RealVectorStateSpace(sc.dim)
        bounds = ob.RealVectorBounds(sc.dim)
        for i, (lo, hi) in enumerate(sc.bounds):
            bounds.setLow(i, float(lo))
            bounds.setHigh(i, float(hi))
        ambient.setBounds(bounds)
        if self.space == "projected":
            css = ob.ProjectedStateSpace(ambient, constraint)
            csi = ob.ConstrainedSpaceInformation(css)
        else:
            if self.space == "atlas":
                css = ob.AtlasStateSpace(ambient, constraint, self.separated)
            else:  # the bindings take no `separate` flag here; set it afterwards
                css = ob.TangentBundleStateSpace(ambient, constraint)
                css.setSeparated(self.separated)
            css.setEpsilon(self.epsilon)
            css.setRho(self.rho)
            css.setExploration(self.exploration)
            css.setAlpha(self.alpha)
            css.setMaxChartsPerExtension(self.max_charts)
            info_cls = ob.ConstrainedSpaceInformation if self.space == "atlas" else ob.TangentBundleSpaceInformation
            csi = info_cls(css)
        css.setDelta(self._delta)
        css.setLambda(self.lambda_)
        ss = og.SimpleSetup(csi)
        ss.setStateValidityChecker(self._checker)
        certified = None
        if self.motion_validator == "certified":
            certified = _CertifiedMotionValidator(csi, csi.getMotionValidator(), sc, self._deadline)
            csi.setMotionValidator(certified)
        start_state = css.allocState()
        start_state.copy(start.tolist())
        goal_region = ob.GoalStates(csi)
        goal_states = []
        for g in goals:
            state = css.allocState()
            state.copy(g.tolist())
            goal_states.append(state)
            goal_region.addState(state)
        if self.space != "projected":
            for state in [start_state, *goal_states]:
                css.anchorChart(state)
        ss.setStartState(start_state)
        ss.setGoal(goal_region)
        ss.setPlanner(self._make_planner(ss, csi, self._range(css)))
        ss.setup()
        t0 = time.perf_counter()
        self._deadline[0] = deadline
        ptc = ob.timedPlannerTerminationCondition(max(0.0, deadline - t0))
        evaluations = [0]
        if max_iterations is not None:
            def capped() -> bool:
                evaluations[0] += 1
                return evaluations[0] > max_iterations
            ptc = ob.plannerOrTerminationCondition(ptc, ob.PlannerTerminationCondition(capped))
        status = ss.solve(ptc)
        info: dict[str, Any] = {"status": status.asString(), "solve_s": time.perf_counter() - t0}
        if max_iterations is not None:
            info["iterations"] = evaluations[0]
        path = None
        if ss.haveExactSolutionPath():
            if self.simplify and deadline > time.perf_counter():
                ss.simplifySolution(deadline - time.perf_counter())
            self._deadline[0] = math.inf  # interpolating the found path must not fail
            solution = ss.getSolutionPath()
            if certified is None:
                solution.interpolate()
                path = np.array([[s[i] for i in range(sc.dim)] for s in solution.getStates()])
            else:
                path = certified.proven_path(solution)
                if path is None:
                    info["status"] = "solution with a refuted motion"
        self._deadline[0] = math.inf
        info.update(constraint.calls)
        if certified is not None:
            info.update(certified.calls)
            csi.setMotionValidator(certified.release())
        if self.space != "projected":
            info["charts"] = css.getChartCount()
        ss.clear()
        return path, info


class OMPLRRTConnect(_OMPLConstrainedPlanner):
    """OMPL's RRT-Connect on a constrained space."""

    id = "ompl-rrtconnect"

    def _make_planner(self, ss, csi, range_: float):
        planner = og.RRTConnect(csi)
        if range_ > 0:
            planner.setRange(range_)
        return planner


class OMPLPRM(_OMPLConstrainedPlanner):
    """OMPL's PRM on a constrained space; it stops at the first solution (an objective with an
    infinite cost threshold), as RRT-Connect does, instead of refining until the budget ends.

    A stage problem of a sequenced manifold gets *one* transition goal, not ``n_transitions``:
    PRM adds every goal after the first from its solution-checking thread, whose Python
    callbacks then wait for the GIL that the main thread holds inside ``solve`` (the 2.0.1
    bindings do not release it) while the main thread waits for PRM's graph lock — a deadlock,
    seen on geometric-v1. The first goal is added on the main thread, which is safe."""

    id = "ompl-prm"
    _max_goals = 1

    def _make_planner(self, ss, csi, range_: float):
        objective = ob.PathLengthOptimizationObjective(csi)
        objective.setCostThreshold(ob.Cost(math.inf))
        ss.setOptimizationObjective(objective)
        return og.PRM(csi)
