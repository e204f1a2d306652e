"""``cup-v1``: move an upright cup between the cabinet's shelves and across its dividers.

The gripper holds a cup (a 330 ml can: radius 35 mm, height 120 mm) by its side; the cup's
axis is the tool's x axis and its centre is the tool centre point, 14 cm along tool0's z.
Upright means the cup axis ``a(q) = R_tcp(q) e_x`` is world-vertical
(:class:`cmpbench.scenarios.arm.upright.UprightAxis`): the constraint rows are its two
horizontal components ``F(q) = (a_x, a_y)`` (yaw about the vertical stays free: a 4-D manifold
in the 6-D joint space) and ``d_M(q)`` is the tilt angle ``atan2(‖a_xy‖, a_z)`` in rad (so the
upside-down roots of ``F`` are at d_M = π, not 0).
"""
from __future__ import annotations

import numpy as np

from cmpbench.queries import query_record
from cmpbench.scenarios.arm.kinematics import solve_ik
from cmpbench.scenarios.arm.scenario import portable
from cmpbench.scenarios.arm.upright import UprightAxis
from cmpbench.scenarios.arm.urdf import Part, Tool
from cmpbench.scenarios.hard_splits import hard_queries
from cmpbench.scenarios.ur5e.base import CabinetScenario
from cmpbench.scenarios.ur5e.cabinet import Cabinet
from cmpbench.scenarios.ur5e.robot import GRIPPER

CUP = Part("cup", "cylinder", (0.035, 0.06), (0.0, 0.0, 0.14), (0.0, np.pi / 2, 0.0), (0.8, 0.1, 0.1, 1.0))
QUERY_SEED = 20261214
#: Joint limits (rad): pan ±π/2, upper arm above the shoulder (lift ∈ [−π, 0]), one elbow and
#: one wrist branch (elbow, wrist 2 ∈ [0, π]); wrists 1 and 3 ±π. These keep one IK branch
#: family, which is what makes the 6-D problem tractable for sampling planners.
BOUNDS = np.array([[-np.pi / 2, np.pi / 2], [-np.pi, 0.0], [0.0, np.pi],
                   [-np.pi, np.pi], [0.0, np.pi], [-np.pi, np.pi]])
#: One slot per compartment half: (compartment, side) with side +1 = left (+y) of the centre.
SLOTS = ((0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1))
#: IK seeds per slot (elbow-up reach into the compartment), found once by exploration.
_SEEDS = {0: (-1.16, 2.36, -1.19), 1: (-1.69, 2.07, -0.38), 2: (-1.72, 1.45, 0.28)}
_PAN = {-1: (-0.83, 0.74), 1: (0.02, 1.59)}


def upright_pose(position, yaw: float) -> np.ndarray:
    """TCP pose with the cup upright and the gripper pointing along ``yaw`` (horizontal)."""
    c, s = np.cos(yaw), np.sin(yaw)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = (0, 0, 1), (s, -c, 0), (c, s, 0), position
    return t


class CupScenario(CabinetScenario):
    id = "cup-v1"
    capabilities = frozenset({"implicit_constraint", "arm", "obstacles", "own_projection"})
    query_sha256 = "e30dfc985750f9805d3f01f6f3abef3105a9e8fbcdcdf3daa259286191fdb5b7"

    tool = Tool(parts=(GRIPPER, CUP), tcp_z=0.14)
    cabinet = Cabinet(front=0.50, centre_y=0.15)

    def __init__(self) -> None:
        super().__init__(UprightAxis("tcp", axis=(1.0, 0.0, 0.0)), BOUNDS)
        # 5.7°: a cup filled to 8 mm below the rim (r 35 mm) spills statically at ~13°; half that leaves room for sloshing
        self.tolerance = 0.1
        self.resolution = 0.02     # rad; ≤ 2 cm of motion at the 0.9 m reach
        self.goal_radius = 0.02

    # ------------------------------------------------------------------ sampling
    def slot_configuration(self, slot: int, rng: np.random.Generator) -> np.ndarray | None:
        """IK for a random upright cup pose in ``SLOTS[slot]`` (None if unreachable or colliding):
        cup 12–20 cm behind the front edge, ±3 cm about the half's centre line, 1–3 cm above the
        shelf, gripper yaw ±0.3 rad."""
        comp, side = SLOTS[slot]
        lo, _ = self.cabinet.compartment(comp)
        pos = (self.cabinet.front + rng.uniform(0.12, 0.20), self.cabinet.centre_y + side * 0.15 + rng.uniform(-0.03, 0.03),
               lo + CUP.size[1] + rng.uniform(0.01, 0.03))
        yaw = rng.uniform(-0.3, 0.3)
        lift, elbow, w1 = _SEEDS[comp]
        pan, w2 = _PAN[side]
        q, ok = solve_ik(self.kin, upright_pose(pos, yaw), np.array([pan, lift, elbow, w1, w2, np.pi / 2]), self.bounds)
        if not ok or not self.is_valid(q[None])[0]:
            return None
        return q

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Half from random joints projected upright, half from IK to random shelf slots."""
        out: list[np.ndarray] = []
        while len(out) < n:
            if len(out) % 2 == 0:
                q, ok = self.project(rng.uniform(self.bounds[:, 0], self.bounds[:, 1]))
                if ok and self.is_valid(q[None])[0]:
                    out.append(q)
            else:
                q = self.slot_configuration(int(rng.integers(len(SLOTS))), rng)
                if q is not None:
                    out.append(q)
        return np.array(out)

    def reference_path(self, query, *, step: float = 0.005) -> np.ndarray | None:
        """A simple on-manifold path for ``query``, or None: the cup is pulled straight out of
        its compartment to a plane in front of the cabinet, carried there to the goal's height
        and side, and pushed in (yaw interpolated), by IK continuation every ``step`` metres.
        A returned path still has to pass the validator; it shows that a query is solvable
        (benchmarks/arm_reference_paths.py), it is not a planner."""
        for out_x in (self.cabinet.front - 0.05, self.cabinet.front - 0.10, self.cabinet.front + 0.04):
            path = self._route(query.start, query.goal, out_x, step)
            if path is not None:
                return path
        return None

    def _route(self, q0, q1, out_x, step):
        (t0, t1) = self.tcp(np.stack([q0, q1]))
        yaw0, yaw1 = np.arctan2(t0[1, 2], t0[0, 2]), np.arctan2(t1[1, 2], t1[0, 2])
        keys = [(t0[:3, 3], yaw0), (np.array([out_x, *t0[1:3, 3]]), yaw0), (np.array([out_x, *t1[1:3, 3]]), yaw1),
                (t1[:3, 3], yaw1)]
        path, q = [q0], q0
        for (pa, ya), (pb, yb) in zip(keys[:-1], keys[1:]):
            n = max(1, int(np.ceil(max(np.linalg.norm(pb - pa), 0.3 * abs(yb - ya)) / step)))
            for a in np.arange(1, n + 1) / n:
                q_next, ok = solve_ik(self.kin, upright_pose(pa + a * (pb - pa), ya + a * (yb - ya)), q, self.bounds)
                if not ok or np.abs(q_next - q).max() > 0.1 or not self.is_valid(q_next[None])[0]:
                    return None
                path.append(q_next)
                q = q_next
        return np.array(path + [q1])

    def _pairs(self, rng: np.random.Generator, n: int, prefix: str) -> list[dict]:
        records = []
        while len(records) < n:
            a, b = rng.choice(len(SLOTS), size=2, replace=False)
            if SLOTS[a][0] == SLOTS[b][0] == 0:      # the bottom compartment has no divider to cross
                continue
            qa, qb = self.slot_configuration(int(a), rng), self.slot_configuration(int(b), rng)
            if qa is not None and qb is not None:
                records.append(query_record(f"{prefix}-{len(records)}", portable(qa), portable(qb),
                                            start_slot=list(SLOTS[a]), goal_slot=list(SLOTS[b])))
        return records

    def hard_candidates(self, rng: np.random.Generator):
        """Slot-to-slot pairs drawn exactly as the other splits draw them (hard rule: the default
        *projected chord fails*)."""
        while True:
            rec = self._pairs(rng, 1, "candidate")[0]
            yield np.array(rec["start"]), np.array(rec["goal"]), rec["meta"]

    def generate_queries(self) -> dict:
        rng = np.random.default_rng(QUERY_SEED)
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "scenarios.ur5e:CupScenario.generate_queries",
                "splits": {"test": self._pairs(rng, 100, "test"), "train": self._pairs(rng, 200, "train"),
                           "warmup": self._pairs(rng, 5, "warmup"), "hard": hard_queries(self, QUERY_SEED)}}
