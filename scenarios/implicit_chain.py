"""``chain-l{L}-w{W}-e{E}-v{V}``: the implicit kinematic chain of OMPL's constrained-planning demo
``ConstrainedPlanningImplicitChain``, a benchmark problem of Kingston, Moll & Kavraki, "Exploring
implicit spaces for constrained sampling-based planning" (IJRR 2019). Page:
``scenarios/docs/chain.md``; the machinery shared with the parallel mechanism is
:mod:`cmpbench.scenarios.ball_mechanism`.

``L`` balls ``p_0 … p_{L−1}`` hang from the origin, ``‖p_i − p_{i−1}‖ = 1`` (``p_{−1}`` = 0); extra
equation 1 puts the end ball on the sphere ``‖p_{L−1}‖ = L − 2``; extras 2–4 tie the balls
``o = L − 5`` … ``o + 3``: ``z_o = z_{o+1}``, ``x_{o+1} = x_{o+2}``, ``z_{o+2} = z_{o+3}``. ``W`` walls
stand on the sphere: wall ``i`` is the slab ``|x − c_i| ≤ r/8 + 0.2`` at ``c_i = −r + (i + 1) ·
2r/(W + 1)`` (``r = L − 2``), closed above ``z > 0.7`` and, below, on the side ``y ≥ 0`` (even
``i``) or ``y ≤ 0`` (odd ``i``); it is tested, as in the demo, only for balls with ``‖p‖ ≥ r − 0.2``.
The demo's start (the chain along +x, its last three balls bent round to the sphere) and goal
(its mirror image along −x) are query ``ompl-0``.

The dials are registered parameters of :class:`ChainScenario` (``cmpbench.registry``): a new
length or wall count is one registration line, its queries one witness search and one
``cmpbench queries ID --write`` away (``scenarios/docs/chain.md``). ``W = 0`` is the wall-free
dial: the same chain and queries with nothing in the way but the ground and the chain itself.

**Queries of version 2: the crossing rule.** The end ball lives on the sphere; the walls cut it
into regions along x. A pair is a query when its end ball starts beyond the outermost wall on
one side and ends beyond it on the other (``x > max(c_i) + r/8 + 0.2`` at one end, ``x < min(c_i)
− r/8 − 0.2`` at the other): it must pass every gap, as the demo's own query does. The wall-free
chain draws by the two-wall rule, as if the walls stood, so both dials pose the same
start–goal distribution.
"""
from __future__ import annotations

import numpy as np

from cmpbench.scenarios.ball_kernels import JOINT_RADIUS, LINK, WALL_WIDTH
from cmpbench.scenarios.ball_mechanism import BallMechanism
from cmpbench.types import CmpbenchError

#: sha256 of each id's frozen query file (``cmpbench queries ID --write`` prints it).
QUERY_SHA256 = {
    "chain-l4-w2-e1-v1": "a4e46e38b16a502f3a7af8f0d8da5783c743db27e69af40221081c27e2f747f7",
    "chain-l5-w2-e1-v1": "66188118bbf14f322f120033b761b78ccd919bc750c482657840f92d711217c4",
    "chain-l5-w2-e2-v1": "667ef3376014675d591196805d303369502f7e3e8877ca00bcb111748e81472e",
    "chain-l5-w2-e3-v1": "a184d1c53ab55af081bfa055cfaa7e81ef82d9711c090ef97b8b6451995053f5",
    "chain-l5-w2-e4-v1": "f5edea8218e138384e9b0021be30e111b3127cf970440b4da6d504f839751f13",
    "chain-l6-w2-e1-v1": "5d1e5a6772a3c657073aff1cffef9997be8a384903f343fce0d6024b0a8c0cfb",
    "chain-l8-w2-e1-v1": "fd6016afd8b2d4e1d3ea2917e7e2d0f9ff66f2aa26f417287fe1f93ea782babb",
    "chain-l12-w2-e1-v1": "b1ac2694985017be1f808b21a361c58b14b02df323e78c18caddf9d7a3a8b878",
    "chain-l16-w2-e1-v1": "dd6a20485cd517f084e15495b48c95a22a00bfac394f70d2c9274fad79709851",
    "chain-l20-w2-e1-v1": "778852fa91bd3e0895a4a4d7bc60b40fa4f7506d8aafd5ccdf58023c6be985c6",
    "chain-l5-w2-e1-v2": "5fb4f4c8f56445c2fb3378473d683ee8e73c13bd9255424bd09bfc3c177f8a4c",
    "chain-l5-w2-e2-v2": "8125a502ba594b03d0565b958d773bb9839087a1ba83fed75d609416f6f57c33",
    "chain-l5-w2-e4-v2": "84a173238c8ae1b870e1546373cf30c0cfce814dc2b18f17b78c38b5e8045fbf",
    "chain-l4-w2-e1-v2": "21f32933e30e7f130f7c85bac1122485d197727c33ca03607e178f27f1519bf6",
    "chain-l6-w2-e1-v2": "27bf8f8836f731d62b6405e28fd0f8a00382cedddecf3949493bed2986b732ec",
    "chain-l5-w2-e3-v2": "eed1c9127ddaaf42176cc8d07bd2c7c0ee397bf75f161735c896804811c1bb3e",
    "chain-l24-w0-e1-v2": "bb87046f905cd765a05cb8aa56261369b4a1ba1ccb0b591cd67a5633e6607890",
    "chain-l4-w0-e1-v2": "729808b52414373490322f230252f4b2ca98b43210b98b7c22ecbb68c20887b8",
    "chain-l5-w0-e1-v2": "eb1fef363ad3cf1650a0a95809345d2e1facb6200d30787898a596141ccf0e17",
    "chain-l6-w0-e1-v2": "cb5b18de2696aabaea545111b50d55a97e8d261c3afc23d29b4e4f373ce5a2c6",
    "chain-l8-w0-e1-v2": "5e3ed248e9bdac409029fa4bb144ba6fcc45b568e298fce4af124ec62d9ad84e",
    "chain-l12-w0-e1-v2": "748bd8890e2d541db2bec7c814dd4e08e358c7b3b96ccae559b3259ebeee303b",
    "chain-l16-w0-e1-v2": "85c4d237931995188767aec0853d3b4b75a56fff0e766eb45a097ba78d5effa9",
    "chain-l20-w0-e1-v2": "c77dbdea9bf8ff0ede56ad3666f5e6dc710ff692573128c242f2096f19334b31",
    "chain-l7-w2-e1-v2": "f2915d92384e2c86e1d2fe8b9af23929d36d98c6304b7d6b218a8de9da1b6689",
    "chain-l8-w2-e1-v2": "3b9faaefe61c1b90924823c09c945e2fd690fc36e41583e234252f3fc9dbb1c7",
}
#: The class names the version-1 files were frozen under (part of their pinned bytes).
FROZEN_CLASS_NAMES = {"chain-l4-w2-e1-v1": "ChainL4", "chain-l5-w2-e1-v1": "ChainL5", "chain-l5-w2-e2-v1": "ChainL5E2",
                      "chain-l5-w2-e3-v1": "ChainL5E3", "chain-l5-w2-e4-v1": "ChainL5E4", "chain-l6-w2-e1-v1": "ChainL6",
                      "chain-l8-w2-e1-v1": "ChainL8", "chain-l12-w2-e1-v1": "ChainL12",
                      "chain-l16-w2-e1-v1": "ChainL16", "chain-l20-w2-e1-v1": "ChainL20"}
#: The walls the wall-free chain's queries are drawn as if they stood (the crossing rule).
RULE_WALLS = 2


def wall_positions(radius: float, n_walls: int) -> np.ndarray:
    """``[W, 3]``: per wall its centre ``x``, half thickness and gap side (the demo's ``Wall``)."""
    step = 2 * radius / (n_walls + 1)
    return np.array([[-radius + (i + 1) * step, radius / 8 + JOINT_RADIUS, 1.0 if i % 2 == 0 else -1.0]
                     for i in range(n_walls)]).reshape(-1, 3)


class ChainScenario(BallMechanism):
    """OMPL's implicit chain: ``links`` balls, ``n_walls`` walls on the sphere, ``extra`` extra
    equations (1–4; the sphere is extra 1), query set ``version``. A variant is the subclass with
    these class attributes (``cmpbench.registry``: ``ChainScenario(links=5, n_walls=2, extra=1,
    version=2)``); its id, seed and pinned sha256 follow from them."""

    links: int
    n_walls: int
    extra: int
    walk_drift = 2.0

    dials = ("links", "n_walls", "extra")

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if all(hasattr(cls, dial) for dial in cls.dials):
            cls._name_variant(f"chain-l{cls.links}-w{cls.n_walls}-e{cls.extra}-v{cls.version}",
                              20261217 + 1000 * cls.links + 100 * cls.n_walls + 10 * cls.extra,
                              QUERY_SHA256, FROZEN_CLASS_NAMES)

    def __init__(self) -> None:
        L, W, E = self.links, self.n_walls, self.extra
        if not (1 <= E <= 4 and 0 <= W <= 2 and L >= (5 if E >= 2 else 3)):
            raise CmpbenchError(f"chain dials L={L}, W={W}, E={E} are outside the demo's range "
                                "(extra 1-4, walls 0-2, links ≥ 5 with extra ≥ 2)")
        self.n_balls = L
        self.radius = float(L - 2)
        self.anchors = np.zeros((1, 3))
        m = np.zeros((L + 1, L + 1))
        for i in range(L):
            m[i, i] = 1.0
            m[i, i - 1 if i else L] -= 1.0        # p_{-1} is the anchor (origin), column L
        m[L, L - 1] = 1.0
        self.norm_m, self.norm_c = m, np.array([LINK] * L + [self.radius])
        o = L - 5
        lin = []
        for ball, axis in ((o, 2), (o + 1, 0), (o + 2, 2))[:E - 1]:
            row = np.zeros(3 * L)
            row[3 * ball + axis], row[3 * (ball + 1) + axis] = 1.0, -1.0
            lin.append(row)
        self.linear = np.array(lin).reshape(-1, 3 * L)
        self.walls = wall_positions(self.radius, W)
        self.wall_shell = self.radius - JOINT_RADIUS
        self.chains = [(0, list(range(L)))]
        self.bounds = np.repeat(np.arange(1, L + 1, dtype=float), 3)[:, None] * np.array([-1.0, 1.0])
        self._setup()

    def demo_start_goal(self) -> tuple[np.ndarray, np.ndarray]:
        L = self.links
        start = np.zeros((L, 3))
        start[:L - 3, 0] = np.arange(1, L - 2)
        start[L - 3] = (L - 3, -1, 0)
        start[L - 2] = (L - 2, -1, 0)
        start[L - 1] = (L - 2, 0, 0)
        goal = start * np.array([-1.0, -1.0, 1.0])
        return start.ravel(), goal.ravel()

    # --------------------------------------------------------------------------- the rule
    @property
    def crossing_edges(self) -> tuple[float, float]:
        """``(lo, hi)``: the end ball is past every wall below ``lo`` or above ``hi`` (the walls'
        outer faces; the wall-free chain's are those of the two-wall chain)."""
        walls = self.walls if len(self.walls) else wall_positions(self.radius, RULE_WALLS)
        return float((walls[:, 0] - walls[:, 1]).min()), float((walls[:, 0] + walls[:, 1]).max())

    def meets_query_rule(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """The crossing rule (module docstring): the end ball starts past every wall on one side
        and ends past every wall on the other."""
        lo, hi = self.crossing_edges
        xs, xg = float(start[-3]), float(goal[-3])
        return (xs > hi and xg < lo) or (xs < lo and xg > hi)

    def draw_scenery(self, ax) -> None:
        """The sphere the end ball stays on and the closed parts of the walls on it."""
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi / 2, 12))
        r = self.radius
        ax.plot_wireframe(r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v), color="0.8", lw=0.4)
        uu, vv = np.meshgrid(np.linspace(0, np.pi, 90), np.linspace(0, np.pi / 2, 30))
        wx, wy, wz = r * np.cos(uu) * np.sin(vv), -r * np.sin(uu) * np.sin(vv), r * np.cos(vv)
        wy = np.concatenate([wy, -wy[:, ::-1]], axis=1)
        wx, wz = np.concatenate([wx, wx[:, ::-1]], axis=1), np.concatenate([wz, wz[:, ::-1]], axis=1)
        for centre, half, side in self.walls:
            closed = (np.abs(wx - centre) <= half) & ((wz > WALL_WIDTH + JOINT_RADIUS) | (side * wy >= 0))
            ax.plot_surface(np.where(closed, wx, np.nan), wy, wz, color="C3", alpha=0.35, linewidth=0)
