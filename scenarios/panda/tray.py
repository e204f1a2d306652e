"""``panda-tray-v1``: carry a tray level between the shelves of a bookshelf.

The Panda holds a 20 × 15 cm tray by a 12 cm handle, gripped between the fingers with the hand
pointing straight down; handle and tray lie in the horizontal plane through the grip, so the
tray is level exactly when the hand's z axis points down. The tool centre point ``tcp`` is the
grip point between the fingertips, 10.5 cm along the hand's z. Level means the tray normal
``a(q) = R_tcp(q) n`` (``n = −e_z``, :data:`NORMAL`) is world-vertical
(:class:`cmpbench.scenarios.arm.upright.UprightAxis`): the constraint rows are its two
horizontal components ``F(q) = (a_x, a_y)`` (the yaw about the vertical stays free: a 5-D
manifold in the 7-D joint space) and ``d_M(q)`` is the tilt angle ``atan2(‖a_xy‖, a_z)`` in rad
(so the upside-down roots of ``F`` are at d_M = π, not 0). Query endpoints hold the tray in the
bookshelf's compartments (:mod:`.bookshelf`), start and goal on different shelves.

**Why a handle and a hand pointing down.** Held directly in front of a horizontal hand, the
tray takes the Panda to its wrist limits: joint 6's upper limit (3.75 rad) is below the
``q2 − q4 + π/2`` a horizontal approach needs at the lower shelves, so the wrist has to flip,
and which flip a pose takes depends on the side of the shelf (joint 7's range leaves a 0.49 rad
gap), which splits the endpoints into IK families joined only by a wrist reconfiguration. With
the hand pointing down (the Panda's ready-pose family, joint 5 near 0) and the handle reaching
through the shelf's opening, the hand stays in front of the boards and every shelf is reached in
one family; endpoints are the IK solutions nearest, in the arm's self-motion, to one preferred
posture :data:`Q_PREF`.
"""
from __future__ import annotations

import numpy as np

from cmpbench.queries import query_record
from cmpbench.scenarios.arm.kinematics import solve_ik
from cmpbench.scenarios.arm.scenario import ArmScenario
from cmpbench.scenarios.arm.upright import UprightAxis
from cmpbench.scenarios.arm.urdf import Part, Tool
from cmpbench.scenarios.hard_splits import hard_queries
from cmpbench.scenarios.panda import bookshelf, robot, spheres
from cmpbench.scenarios.panda.robot import FINGERS
from cmpbench.scenarios.arm.scenario import portable

GRIP = 0.105                     # the fingertips' centre on the hand's z (m)
HANDLE = 0.12                    # handle length from the grip to the tray's near edge (m)
#: Tray half extents (m; hand frame): 15 cm deep (along the handle, the hand's x), 20 cm wide,
#: 12 mm thick.
TRAY_HALF = (0.075, 0.10, 0.006)
TRAY_CENTRE = (HANDLE + TRAY_HALF[0], 0.0, GRIP)
HANDLE_PART = Part("handle", "box", (HANDLE / 2 + 0.005, 0.008, 0.005), (HANDLE / 2 - 0.005, 0.0, GRIP),
                   rgba=(0.35, 0.25, 0.15, 1.0))
TRAY = Part("tray", "box", TRAY_HALF, TRAY_CENTRE, rgba=(0.75, 0.55, 0.3, 1.0))
TOOL = Tool(parts=(FINGERS, HANDLE_PART, TRAY), tcp_z=GRIP)
NORMAL = (0.0, 0.0, -1.0)
QUERY_SEED = 20261217
#: Joint limits (rad): Franka's documented position limits of the Panda's arm joints (the
#: URDF's ``soft_lower_limit``/``soft_upper_limit``).
BOUNDS = np.array([[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                   [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]])
#: The preferred posture of the endpoints' IK: the ready-pose family, hand down, its x axis
#: (the handle) pointing forward.
Q_PREF = np.array([0.0, 0.3, 0.0, -2.0, 0.0, 2.3, np.pi / 4])
#: One slot per half of the lower two compartments: (compartment, side), side +1 = left (+y).
#: The top compartment is out of reach: a tray there (≥ 0.66 m high, ≥ 0.70 m out) would put
#: the hand, pointing down, beyond the Panda's full extension.
SLOTS = tuple((comp, side) for comp in range(2) for side in (-1, 1))


def level_pose(position, yaw: float) -> np.ndarray:
    """Tray pose (centre ``position``), level, its depth axis along ``yaw`` (horizontal)."""
    c, s = np.cos(yaw), np.sin(yaw)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = (0, 0, 1), (s, -c, 0), (c, s, 0), position
    return t


#: The tray frame (x: its normal, z: its depth axis, away from the hand; :func:`level_pose`) in
#: the tcp frame, and ``tcp = tray · TCP_IN_TRAY``.
TRAY_IN_TCP = np.array([[0.0, 0.0, 1.0, TRAY_CENTRE[0]], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
TCP_IN_TRAY = np.linalg.inv(TRAY_IN_TCP)


class TrayScenario(ArmScenario):
    id = "panda-tray-v1"
    capabilities = frozenset({"implicit_constraint", "arm", "obstacles", "own_projection"})
    query_sha256 = "33e268b016ceb9ee022bff8a863448d83787682f83081d58858d3906cf6f54e5"

    #: From behind the robot's left shoulder into the bookshelf.
    camera_target = (0.6, 0.0, 0.35)

    def __init__(self) -> None:
        super().__init__(robot.arm(TOOL), UprightAxis("tcp", axis=NORMAL), BOUNDS, bookshelf.boxes(),
                         spheres=spheres.load(), clearance_spheres=robot.clearance_spheres(TOOL))
        # 5.7°, as cup-v1: a glass on the tray filled to 8 mm below its rim (r 35 mm) spills at ~13°
        self.tolerance = 0.1
        self.resolution = 0.02     # rad; ≤ 2.5 cm of motion at the ~1.2 m reach of the tray's far corners
        self.goal_radius = 0.02

    # ------------------------------------------------------------------ kinematics
    def tray_pose(self, q: np.ndarray) -> np.ndarray:
        """``[N, 4, 4]`` tray frames (x: the normal, z: its depth axis, away from the hand)."""
        return self.tcp(q) @ TRAY_IN_TCP

    def preferred_ik(self, tray: np.ndarray, iters: int = 30) -> tuple[np.ndarray, bool]:
        """The IK solution for the tray pose ``tray`` nearest to :data:`Q_PREF` within the arm's
        self-motion, from ``Q_PREF``: alternately a step to ``Q_PREF`` in the null space of the
        hand's Jacobian (which keeps the hand's pose to first order) and damped least squares back
        onto the pose, until the joints stop moving (deterministic)."""
        target = tray @ TCP_IN_TRAY
        q, ok = solve_ik(self.kin, target, Q_PREF, self.bounds)
        for _ in range(iters):
            if not ok:
                break
            q_next, ok = solve_ik(self.kin, target, self._null_step(q, Q_PREF), self.bounds)
            if np.abs(q_next - q).max() < 1e-9:
                return q_next, ok
            q = q_next
        return q, ok

    def _null_step(self, q, q_ref):
        jac = self.kin.tip_and_jacobian(q[None])[1][0]
        null = np.eye(self.dim) - np.linalg.pinv(jac) @ jac
        return np.clip(q + null @ (q_ref - q), self.bounds[:, 0], self.bounds[:, 1])

    # ------------------------------------------------------------------ sampling
    def slot_configuration(self, slot: int, rng: np.random.Generator) -> np.ndarray | None:
        """IK (:meth:`preferred_ik`) for a random level tray pose in ``SLOTS[slot]`` (None if
        unreachable or colliding): tray centre 10–16 cm behind the boards' front edge, 20 ± 4 cm
        to the side of the centre line, 4–8 cm above the board, yaw ±0.3 rad."""
        comp, side = SLOTS[slot]
        lo, _ = bookshelf.compartment(comp)
        pos = (bookshelf.front() + rng.uniform(0.10, 0.16), side * 0.2 + rng.uniform(-0.04, 0.04),
               lo + rng.uniform(0.04, 0.08))
        q, ok = self.preferred_ik(level_pose(pos, rng.uniform(-0.3, 0.3)))
        if not ok or not self.is_valid(q[None])[0]:
            return None
        return q

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Half from random joints projected level, half from IK to random shelf slots."""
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

    # ------------------------------------------------------------------ reference paths
    def reference_path(self, query, *, step: float = 0.005) -> np.ndarray | None:
        """A simple on-manifold path for ``query``, or None: the tray is pulled straight out of its
        compartment to a plane in front of the bookshelf, carried there to the goal's height and
        side, and pushed in (yaw interpolated), by IK continuation every ``step`` metres. The arm
        is redundant, so the two ends are traced from the start and from the goal, and the carry
        between them also pulls the joints, in the hand's null space, along the straight
        joint-space line between the traced ends. A returned path still has to pass the
        validator; it shows that a query is solvable (benchmarks/arm_reference_paths.py --scenario panda-tray-v1), it is
        not a planner."""
        for out_x in (bookshelf.front() - 0.12, bookshelf.front() - 0.17, bookshelf.front() - 0.07):
            path = self._route(query.start, query.goal, out_x, step)
            if path is not None:
                return path
        return None

    def _route(self, q0, q1, out_x, step):
        t0, t1 = self.tray_pose(np.stack([q0, q1]))
        yaw0, yaw1 = np.arctan2(t0[1, 2], t0[0, 2]), np.arctan2(t1[1, 2], t1[0, 2])
        out0, out1 = np.array([out_x, *t0[1:3, 3]]), np.array([out_x, *t1[1:3, 3]])
        head = self._trace(q0, [(t0[:3, 3], yaw0), (out0, yaw0)], step)
        tail = self._trace(q1, [(t1[:3, 3], yaw1), (out1, yaw1)], step)
        if head is None or tail is None:
            return None
        carry = self._trace(head[-1], [(out0, yaw0), (out1, yaw1)], step, pull_to=tail[-1])
        if carry is None or np.abs(carry[-1] - tail[-1]).max() > 0.05:
            return None
        return np.concatenate([head, carry[1:], tail[::-1]])

    def _trace(self, q, keys, step, pull_to=None):
        """IK continuation from ``q`` through the tray poses ``keys`` ((position, yaw), the first
        ``q``'s own), the joints pulled in the null space towards :data:`Q_PREF` or, with
        ``pull_to``, along the line ``q → pull_to``. None where a step fails, jumps (> 0.1 rad) or collides."""
        path, q_start = [q], q
        (pa, ya), (pb, yb) = keys
        n = max(1, int(np.ceil(max(np.linalg.norm(pb - pa), 0.3 * abs(yb - ya)) / step)))
        for a in np.arange(1, n + 1) / n:
            seed = self._null_step(q, Q_PREF if pull_to is None else q_start + a * (pull_to - q_start))
            q_next, ok = solve_ik(self.kin, level_pose(pa + a * (pb - pa), ya + a * (yb - ya)) @ TCP_IN_TRAY, seed,
                                  self.bounds)
            if not ok or np.abs(q_next - q).max() > 0.1 or not self.is_valid(q_next[None])[0]:
                return None
            path.append(q_next)
            q = q_next
        return np.array(path)

    # ------------------------------------------------------------------ queries
    def _pairs(self, rng: np.random.Generator, n: int, prefix: str) -> list[dict]:
        records = []
        while len(records) < n:
            a, b = rng.choice(len(SLOTS), size=2, replace=False)
            if SLOTS[a][0] == SLOTS[b][0]:          # start and goal on different shelves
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
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "cmpbench.scenarios.panda:TrayScenario.generate_queries",
                "splits": {"test": self._pairs(rng, 30, "test"), "train": self._pairs(rng, 100, "train"),
                           "warmup": self._pairs(rng, 5, "warmup"), "hard": hard_queries(self, QUERY_SEED)}}
