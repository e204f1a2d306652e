"""``door-v1``: open the cabinet door by its handle.

The gripper holds the handle bar, so the tool centre point frame (13 cm along tool0's z, on
the bar axis between the fingers) must equal the handle frame ``H(θ)`` at some door angle
``θ ∈ [0, θ_max]`` (see :class:`cmpbench.scenarios.ur5e.cabinet.Door`): a pose on an arc about
the hinge (:class:`cmpbench.scenarios.arm.arc.PoseOnArc`, 5 rows, a 1-D manifold, one curve per
IK branch), with ``d_M`` the distance to the nearest handle pose in metres, the rotation error
weighted by ℓ = 0.1 m (a rotation by ``e`` rad moves the fingertips, 10 cm out, by about
``ℓe``). The door panel is a moving obstacle posed at ``θ(q)`` clamped to ``[0, θ_max]``
(:class:`cmpbench.scenarios.arm.obstacles.HingedPanel`); the handle itself is held, not an
obstacle.
"""
from __future__ import annotations

import numpy as np

from cmpbench.queries import query_record
from cmpbench.scenarios.arm.kinematics import solve_ik
from cmpbench.scenarios.arm.scenario import portable
from cmpbench.scenarios.arm.urdf import Tool
from cmpbench.scenarios.hard_splits import door_candidates, door_far_chord, hard_queries
from cmpbench.scenarios.ur5e.base import CabinetScenario
from cmpbench.scenarios.ur5e.cabinet import Cabinet, Door
from cmpbench.scenarios.ur5e.robot import GRIPPER

QUERY_SEED = 20261215
LEVER = 0.1                      # ℓ (m) weighting the orientation error in d_M
#: Joint limits (rad): the door sweeps the arm through pan ∈ [1.3, 2.9], so pan ∈ [0, π];
#: lift ∈ [−π, 0], one elbow and one wrist branch (elbow, wrist 2 ∈ [0, π]); wrists 1, 3 ±π.
BOUNDS = np.array([[0.0, np.pi], [-np.pi, 0.0], [0.0, np.pi], [-np.pi, np.pi], [0.0, np.pi], [-np.pi, np.pi]])
#: IK seed of the kept branch at θ = 0, found once by exploration; the branch is followed by
#: continuation in θ from there.
BRANCH_SEED = np.array([0.0, -2.5, 1.0, 2.0, -1.57, -1.57])
ARC_STEPS = 158                  # continuation steps over [0, θ_max] (0.01 rad each)


class DoorScenario(CabinetScenario):
    id = "door-v1"
    capabilities = frozenset({"implicit_constraint", "arm", "obstacles", "own_projection"})
    query_sha256 = "4efcb35556c247f20b947158ab7606585eb8bf21aefcfba3a8019940ba90b181"

    tool = Tool(parts=(GRIPPER,), tcp_z=0.13)
    cabinet = Cabinet(front=0.35, centre_y=0.5)

    def __init__(self) -> None:
        self.door = Door(self.cabinet, handle_z=0.40)
        self.panel = self.door.obstacle()
        super().__init__(self.door.arc("tcp", LEVER), BOUNDS, moving=(self.panel,))
        self.tolerance = 0.01     # m: ~1 cm at the fingers, what a parallel gripper on a 24 mm bar absorbs
        self.resolution = 0.02
        self.goal_radius = 0.02
        self._arc: np.ndarray | None = None

    def door_angle(self, q: np.ndarray) -> np.ndarray:
        """θ implied by the tool positions at configurations ``[N, 6]`` (unclamped, wrapped to [−π, π))."""
        return self.task.angle(self.tcp(q)[:, :3, 3])

    # ------------------------------------------------------------------ sampling
    @property
    def arc(self) -> np.ndarray:
        """The kept IK branch: configurations at ``ARC_STEPS + 1`` door angles over [0, θ_max],
        by continuation from :data:`BRANCH_SEED` (deterministic)."""
        if self._arc is None:
            thetas = np.linspace(0.0, self.door.theta_max, ARC_STEPS + 1)
            q, ok = solve_ik(self.kin, self.task.frames(0.0), BRANCH_SEED, self.bounds)
            out = []
            for th in thetas:
                q, ok = solve_ik(self.kin, self.task.frames(th), q, self.bounds)
                if not ok:
                    raise RuntimeError(f"door-v1: the IK branch is lost at θ = {th:.3f}")
                out.append(q)
            self._arc = np.array(out)
        return self._arc

    def at_angle(self, theta: float) -> np.ndarray:
        """The kept branch's configuration at door angle ``theta`` (IK from the nearest arc point)."""
        arc = self.arc
        i = int(round(theta / self.door.theta_max * ARC_STEPS))
        q, ok = solve_ik(self.kin, self.task.frames(theta), arc[min(max(i, 0), ARC_STEPS)], self.bounds)
        if not ok:
            raise RuntimeError(f"door-v1: IK failed at θ = {theta:.3f}")
        return q

    def reference_path(self, query) -> np.ndarray:
        """The kept branch from the query's start angle to its goal angle (0.01 rad steps):
        shows that the query is solvable (benchmarks/arm_reference_paths.py); not a planner."""
        a, b = (float(self.door_angle(x[None])[0]) for x in (query.start, query.goal))
        thetas = np.linspace(a, b, max(2, int(np.ceil(abs(b - a) / 0.01)) + 1))
        return np.array([query.start] + [self.at_angle(t) for t in thetas[1:-1]] + [query.goal])

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        out: list[np.ndarray] = []
        while len(out) < n:
            q = self.at_angle(rng.uniform(0.0, self.door.theta_max))
            if self.is_valid(q[None])[0]:
                out.append(q)
        return np.array(out)

    def _pairs(self, rng, n, prefix):
        records = []
        while len(records) < n:
            a, b = rng.uniform(0.0, 0.5), rng.uniform(1.2, self.door.theta_max)
            qa, qb = self.at_angle(a), self.at_angle(b)
            if self.is_valid(np.stack([qa, qb])).all():
                records.append(query_record(f"{prefix}-{len(records)}", portable(qa), portable(qb),
                                            start_theta=round(a, 6), goal_theta=round(b, 6)))
        return records

    #: Hard queries: 25 (the door has a single, short family of queries).
    hard_count = 25

    def hard_candidates(self, rng: np.random.Generator):
        """Door-angle pairs in either order (:func:`~cmpbench.scenarios.hard_splits.door_candidates`)."""
        return door_candidates(self, rng)

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """*Chord far off the manifold* (the projected chord never fails on the door)."""
        return door_far_chord(self, start, goal)

    def generate_queries(self) -> dict:
        """30 test pairs from closed or partly open (θ ∈ [0, 0.5]) to open (θ ∈ [1.2, π/2]),
        all on the kept branch, whose continuation over [0, θ_max] is collision-free (tested)."""
        rng = np.random.default_rng(QUERY_SEED)
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "scenarios.ur5e:DoorScenario.generate_queries",
                "splits": {"test": self._pairs(rng, 30, "test"), "train": self._pairs(rng, 100, "train"),
                           "warmup": self._pairs(rng, 5, "warmup"), "hard": hard_queries(self, QUERY_SEED)}}
