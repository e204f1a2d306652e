"""``dual-ur5e-box-v1``: two UR5e arms carry a box over a wall between two stations on a table.

The dual-arm carrying problem of the constrained-planning literature (Berenson, Srinivasa &
Kuffner, "Task space regions", IJRR 2011, and "Manipulation planning on constraint manifolds",
ICRA 2009, CBiRRT's closed-chain examples; Qureshi et al., "Constrained motion planning networks
X", IEEE T-RO 2021, dual-arm box carrying): both grippers hold one rigid box, so the pose of arm
b's tool frame relative to arm a's is fixed — a closed kinematic chain, six equalities
(:class:`cmpbench.scenarios.arm.relative_pose.RelativePose`) on the 12 joints of both arms, a
6-D manifold (the box's pose). The box is a tool part of arm a: its pose is arm a's forward
kinematics, and it is collision-checked against the table, the wall, arm a's links beyond its
own gripper and all of arm b but the gripper and flange that hold it (:mod:`.robot`).

The scene (metres; world z up, the table top at z = −5 mm): the arms' bases 1.24 m apart on the
x axis; two stations on the table at y = ±``STATION_Y`` between them, where the box stands 1–3 cm
above the table; between the stations a wall (``WALL``: 4 cm thick, ``WALL_HEIGHT`` tall, 70 cm
long along x, so the arms' bases stand clear of it) that the box must be lifted over. Every query
moves the box from one station to the other.
"""
from __future__ import annotations

import numpy as np

from cmpbench.queries import query_record
from cmpbench.scenarios.arm.kinematics import solve_ik
from cmpbench.scenarios.arm.relative_pose import RelativePose
from cmpbench.scenarios.arm.scenario import ArmScenario
from cmpbench.scenarios.dual_ur5e import robot
from cmpbench.scenarios.hard_splits import hard_queries
from cmpbench.scenarios.arm.scenario import portable
from cmpbench.scenarios.ur5e.cabinet import table_box
from cmpbench.scenarios.ur5e.cup import upright_pose

QUERY_SEED = 20261217
LEVER = 0.1                      # ℓ (m) weighting the rotation error in d_M, as in door-v1
#: Joint limits per arm (rad), the same for both (the arms are mirrored through the world z axis):
#: pan ±π/2, upper arm above the shoulder (lift ∈ [−π, 0]), one elbow and one wrist branch
#: (elbow, wrist 2 ∈ [0, π]), wrists 1 and 3 ±π — one IK branch family per arm, as in cup-v1, so
#: each box pose has at most one configuration and the manifold is a graph over the box's poses.
ARM_BOUNDS = np.array([[-np.pi / 2, np.pi / 2], [-np.pi, 0.0], [0.0, np.pi],
                       [-np.pi, np.pi], [0.0, np.pi], [-np.pi, np.pi]])
BOUNDS = np.concatenate([ARM_BOUNDS, ARM_BOUNDS])
#: The wall's height (m) sets how far the box must be lifted (about 7 cm: it stands 1–3 cm above
#: the table). The lift is a detour that a sampler's trees reach only by spreading over the 6-D
#: manifold of box poses, so it sets the queries' difficulty: on pairs drawn like the train split,
#: OMPL's atlas RRT-Connect needed 3–30 s per query (and failed some at 30 s) with a 20 cm wall,
#: 1–13 s (1 of 14 failed) at 12 cm and 1–11 s at 8 cm.
WALL_HEIGHT = 0.08
WALL = ("wall", np.array([0.0, 0.0, WALL_HEIGHT / 2 - 0.005]), np.array([0.35, 0.02, WALL_HEIGHT / 2 + 0.005]))
#: Stations' centre lines (m) and the heading spread (rad): the box (±10 cm in y) stands 11–17 cm
#: clear of the wall, and wrist 2 within [0.25, 2.6] rad, clear of its singular values 0 and π.
STATION_Y = 0.25
STATION_YAW = 0.2
#: Box centre height (m) on the carry, 6 cm above the wall with the box level.
CARRY_Z = WALL_HEIGHT + robot.BOX_HALF[0] + 0.06
#: The box frame (arm a's tool centre point frame) with the box level: x up; its centre lies
#: ``BOX_HALF[2]`` along z from the frame's origin.
HALF_LENGTH = robot.BOX_HALF[2]
#: Arm b's tool frame in arm a's: across the box (2 × its half length along z), turned by π about x.
RELATIVE = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 2 * HALF_LENGTH], [0, 0, 0, 1.0]])
#: IK seed per arm (pan for the box at y = 0, lift, elbow, wrists 1–3), found once by exploration.
SEED = np.array([0.07, -1.2, 2.0, -0.8, 1.64, 1.57])


def box_frames(centre, yaw: float, tilt=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Tool frames of arms a and b holding the box at ``centre`` with heading ``yaw`` (of arm a's
    approach direction about the vertical) and ``tilt`` (rotations about the box's z, then y axis)."""
    ta = upright_pose(np.zeros(3), yaw)
    if tilt != (0.0, 0.0):
        roll, pitch = tilt
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1.0]])
        ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
        ta[:3, :3] = ta[:3, :3] @ rz @ ry
    ta[:3, 3] = np.asarray(centre, float) - HALF_LENGTH * ta[:3, 2]
    return ta, ta @ RELATIVE


class DualBoxScenario(ArmScenario):
    """The two arms, the table, the wall and the closed-chain constraint (module docstring)."""

    id = "dual-ur5e-box-v1"
    capabilities = frozenset({"implicit_constraint", "arm", "obstacles", "own_projection"})
    query_sha256 = "3384da83d6cb33287102b11c68cdb3f3837010f69cd48db006cd9ce1107430f8"

    def __init__(self) -> None:
        task = RelativePose("a_tcp", "b_tcp", RELATIVE, LEVER)
        super().__init__(robot.arm(), task, BOUNDS, [WALL, table_box((-1.0, 1.0), (-0.9, 0.9))],
                         spheres=robot.spheres(), clearance_spheres=robot.clearance_spheres())
        # m: a 1 cm slip at the grasp (the rotation weighted by ℓ = 0.1 m: 0.1 rad ≈ 1 cm at the
        # pads), what rubber pads on a cardboard box absorb; as door-v1's grasp of its handle
        self.tolerance = 0.01
        self.resolution = 0.02
        self.goal_radius = 0.02

    #: From behind arm a's left shoulder, far enough for both arms.
    camera_target = (0.0, 0.0, 0.3)
    camera_distance = 1.9

    # ------------------------------------------------------------------ sampling
    def box_configuration(self, centre, yaw: float, tilt=(0.0, 0.0), seed: np.ndarray | None = None) -> np.ndarray | None:
        """Both arms' IK for the box at ``centre``/``yaw``/``tilt`` (None if unreachable within the
        limits or invalid); ``seed``: a 12-joint start (default: :data:`SEED` panned at the box)."""
        ta, tb = box_frames(centre, yaw, tilt)
        if seed is None:
            seed = np.concatenate([SEED, SEED])
            seed[[0, 6]] += 3.0 * np.array([centre[1], -centre[1]])     # pan follows the box sideways
        q, ok_a = solve_ik(self.kin, ta, seed, self.bounds, tip=0)
        q, ok_b = solve_ik(self.kin, tb, q, self.bounds, tip=1)
        if not (ok_a and ok_b):
            return None
        q, ok = self.project(q)
        if not ok or not self.is_valid(q[None])[0]:
            return None
        return q

    def station_configuration(self, side: int, rng: np.random.Generator) -> np.ndarray | None:
        """The box at station ``side`` (+1: y > 0): centre ±3 cm about the station, 1–3 cm above
        the table, heading ±``STATION_YAW``."""
        centre = (rng.uniform(-0.03, 0.03), side * STATION_Y + rng.uniform(-0.03, 0.03),
                  robot.BOX_HALF[0] + rng.uniform(0.01, 0.03) - 0.005)
        return self.box_configuration(centre, rng.uniform(-STATION_YAW, STATION_YAW))

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """IK of both arms for random box poses: centre over the table between the arms, heading
        ±0.5 rad, tilt ±0.3 rad about two axes."""
        out: list[np.ndarray] = []
        while len(out) < n:
            centre = rng.uniform((-0.12, -0.45, 0.08), (0.12, 0.45, 0.6))
            q = self.box_configuration(centre, rng.uniform(-0.5, 0.5), tuple(rng.uniform(-0.3, 0.3, 2)))
            if q is not None:
                out.append(q)
        return np.array(out)

    def box_pose(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """The box's centre ``[3]`` and heading (rad) at configuration ``q`` (arm a's kinematics)."""
        t = self.tcp(q)[0]
        return t[:3, 3] + HALF_LENGTH * t[:3, 2], float(np.arctan2(t[1, 2], t[0, 2]))

    def reference_path(self, query, *, step: float = 0.005) -> np.ndarray | None:
        """A simple on-manifold path for ``query``, or None: the box, level, is lifted to
        ``CARRY_Z``, carried over the wall to above the goal (heading interpolated) and lowered, by
        IK continuation of both arms every ``step`` metres. A returned path still has to pass the
        validator; it shows that a query is solvable, it is not a planner."""
        (c0, y0), (c1, y1) = self.box_pose(query.start[None]), self.box_pose(query.goal[None])
        keys = [(c0, y0), (np.array([*c0[:2], CARRY_Z]), y0), (np.array([*c1[:2], CARRY_Z]), y1), (c1, y1)]
        path, q = [query.start], query.start
        for (pa, ya), (pb, yb) in zip(keys[:-1], keys[1:]):
            n = max(1, int(np.ceil(max(np.linalg.norm(pb - pa), 0.3 * abs(yb - ya)) / step)))
            for a in np.arange(1, n + 1) / n:
                q_next = self.box_configuration(pa + a * (pb - pa), ya + a * (yb - ya), seed=q)
                if q_next is None or np.abs(q_next - q).max() > 0.1:
                    return None
                path.append(q_next)
                q = q_next
        return np.array(path + [query.goal])

    def _pairs(self, rng: np.random.Generator, n: int, prefix: str) -> list[dict]:
        records = []
        while len(records) < n:
            side = int(rng.choice([-1, 1]))
            qa, qb = self.station_configuration(side, rng), self.station_configuration(-side, rng)
            if qa is not None and qb is not None:
                records.append(query_record(f"{prefix}-{len(records)}", portable(qa), portable(qb),
                                            start_station=side, goal_station=-side))
        return records

    #: Hard queries: 25 (a 12-joint query is expensive to plan).
    hard_count = 25

    def hard_candidates(self, rng: np.random.Generator):
        """Station-to-station pairs drawn exactly as the other splits draw them (hard rule: the
        default *projected chord fails*)."""
        while True:
            rec = self._pairs(rng, 1, "candidate")[0]
            yield np.array(rec["start"]), np.array(rec["goal"]), rec["meta"]

    def generate_queries(self) -> dict:
        """Test 30, train 100, warm-up 5 station-to-station pairs (either direction), and the hard split."""
        rng = np.random.default_rng(QUERY_SEED)
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "scenarios.dual_ur5e:DualBoxScenario.generate_queries",
                "splits": {"test": self._pairs(rng, 30, "test"), "train": self._pairs(rng, 100, "train"),
                           "warmup": self._pairs(rng, 5, "warmup"), "hard": hard_queries(self, QUERY_SEED)}}
