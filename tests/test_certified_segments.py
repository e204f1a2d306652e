"""Certified segment checks: paths that cut an obstacle between their samples are rejected, and
the certified check never accepts what a dense check rejects."""
import numpy as np
import pytest

from cmpbench import Query, make_scenario, validate
from cmpbench.certify import segments_hit_boxes
from cmpbench.testing import dense_segments_free
from cmpbench.validator import sampled_verdict
from cmpbench.scenarios.geometric import A, C

DEPTH = 0.0095           # how far the chord cuts into the box corner
CORNER = np.array([0.5, 3.0])   # a vertical edge of the first box (|x| ≤ 0.5, |y| ≤ 3, z ∈ [0.5, 3.5])


@pytest.fixture(scope="module")
def obstacles():
    return make_scenario("geometric-obstacles-v1")


def on_upper_sheet(xy):
    xy = np.atleast_2d(xy)
    return np.column_stack([xy, A * (xy ** 2).sum(1) + C])


def corner_cut(angle, t_cut, length=0.09):
    """Two surface points 0.09 apart, outside the boxes, whose chord is ``DEPTH`` inside the box
    edge at parameter ``t_cut`` (between the validator's samples at t = 0, ½, 1)."""
    d = np.array([-np.cos(angle), np.sin(angle)])
    inside = CORNER - DEPTH
    return on_upper_sheet(np.stack([inside - t_cut * length * d, inside + (1 - t_cut) * length * d]))


# 13 cuts; all but the last fall between the samples at t = 0, ½, 1 (the last is at a sample)
CUTS = ([(angle, t) for angle in np.radians([40, 45, 50]) for t in (0.2, 0.25, 0.3)]
        + [(np.radians(45), t) for t in (0.7, 0.75, 0.8, 0.5)])


def test_corner_cuts_are_rejected_though_every_sample_passes(obstacles):
    sampled_accepts = 0
    for angle, t_cut in CUTS:
        path = corner_cut(angle, t_cut)
        assert obstacles.is_valid(path).all() and obstacles.manifold_distance(path).max() < 1e-9
        chord = path[0] + t_cut * (path[1] - path[0])
        assert not obstacles.collision_free(chord[None])[0]             # the chord is in the box
        query = Query("cut", path[0], path[1])
        sampled_accepts += sampled_verdict(obstacles, query, path) == ""
        v = validate(obstacles, query, path)
        assert v.status == "invalid_path" and "obstacle" in v.reason, v.reason
        assert v.sampled_status in ("success", "invalid_path")
    assert sampled_accepts == len(CUTS) - 1      # the old judge is fooled by all but the sampled one


def test_segment_through_a_box_face_is_rejected(obstacles):
    # x = 2.5 on the upper sheet, across the second box (|x| ≤ 3, |y| ≤ 0.5): both ends outside
    path = on_upper_sheet([[2.5, -0.6], [2.5, 0.6]])
    assert obstacles.is_valid(path).all()
    v = validate(obstacles, Query("face", path[0], path[1]), path)
    assert v.status == "invalid_path" and "obstacle" in v.reason
    # the same ends routed around the box's end (x > 3): no obstacle, but the chords leave the sheet
    assert obstacles.segment_free(path[0], path[0]) and not obstacles.segment_free(path[0], path[1])


def test_slab_test_is_exact_on_faces_edges_and_parallels():
    box = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0]])
    a = np.array([[2.0, 0, 0], [2.0, 1.0, 0], [2.0, 1.0 + 1e-9, 0], [1.0, -3, 0], [1.0 + 1e-9, -3, 0],
                  [0.5, 0.5, 0.5], [3.0, 0, 0], [2.0, 2.0, 0]])
    b = np.array([[1.5, 0, 0], [-2.0, 1.0, 0], [-2.0, 1.0 + 1e-9, 0], [1.0, 3, 0], [1.0 + 1e-9, 3, 0],
                  [0.5, 0.5, 0.5], [1.0, 0, 0], [1.0 + 1e-9, 0.0, 0]])
    expected = [False, True, False, True, False, True, True, False]
    assert segments_hit_boxes(a, b, box).tolist() == expected


def test_sphere_chord_and_band(sphere):
    # a chord between two sphere points dips h²/8 below the surface: 0.3 apart -> 0.011 < 0.02
    assert sphere.segment_free(np.array([1.0, 0, 0.5]) / np.hypot(1, 0.5), np.array([1.0, 0.3, 0.5]) / np.linalg.norm([1, 0.3, 0.5]))
    ok, reason = sphere.certify_segment(np.array([0.0, 1.0, 0.2]), np.array([0.0, 1.0, -0.2]) )
    assert not ok and "collision" in reason           # through the band


def random_short_segments(scenario, n, rng, max_length):
    """Segments from manifold samples (near the obstacles where there are any) in random
    directions; half of the ends are projected back onto the manifold, half are not."""
    starts = scenario.sample_on_manifold(32 * n, rng)
    starts = starts[np.argsort(scenario.clearance_numpy(starts), kind="stable")]   # +inf without obstacles
    starts = starts[:n]
    direction = rng.normal(size=starts.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    ends = starts + direction * rng.uniform(0, max_length, (n, 1))
    projected = rng.random(n) < 0.5
    ends[projected] = np.array([scenario.project(e)[0] for e in ends[projected]])
    return starts, ends


# geometric: tolerance 0.2 and thick boxes leave short random segments almost nothing to reject
# (the corner-cut tests above cover the boxes); sphere and bunny have plenty
@pytest.mark.parametrize("sid, max_length, n, min_rejected", [
    ("sphere-v1", 0.1, 1600, 50), ("geometric-obstacles-v1", 0.12, 1250, 0), ("geometric-v1", 0.12, 1100, 0),
    ("bunny-v1", 0.03, 1100, 10)])
def test_certified_never_accepts_what_a_dense_check_rejects(sid, max_length, n, min_rejected):
    scenario = make_scenario(sid)
    rng = np.random.default_rng(11)
    a, b = random_short_segments(scenario, n, rng, max_length)
    keep = scenario.is_valid(a) & scenario.is_valid(b)
    a, b = a[keep], b[keep]
    assert len(a) >= 1000
    certified = np.array([not r for r in scenario.certify_segments(a, b)])
    dense = dense_segments_free(scenario, a, b)
    assert not np.any(certified & ~dense)                 # zero false accepts
    assert certified.sum() >= 0.5 * dense.sum()           # and not trivially rejecting everything
    assert (~certified).sum() >= min_rejected              # the sample holds segments to reject


# ------------------------------------------------------------------------------------ the arm
@pytest.fixture(scope="module")
def cup():
    return make_scenario("cup-v1")


def test_arm_swinging_through_a_board_is_rejected(cup):
    start = {q.id: q for q in cup.queries("test")}["test-0"].start
    a, b = start.copy(), start.copy()
    b[0] += 0.25                                   # pan: the arm swings sideways out of its compartment
    assert cup.is_valid(np.stack([a, b])).all() and cup.manifold_distance(np.stack([a, b])).max() < 1e-6
    assert not cup.is_valid(np.linspace(a, b, 200)).all()
    ok, reason = cup.certify_segment(a, b)
    assert not ok and "collision" in reason


def test_arm_clipping_a_divider_between_samples_is_rejected(cup):
    # the gripper clips the top divider's edge by 0.5 mm over 0.01 rad of pan, between the two
    # ends of a segment shorter than the sampled check's resolution
    start = {q.id: q for q in cup.queries("test")}["test-39"].start
    a, b = start.copy(), start.copy()
    a[0] += 0.0412
    b[0] += 0.0516
    path = np.stack([a, b])
    assert cup.is_valid(path).all() and np.linalg.norm(b - a) < cup.resolution
    assert not cup.is_valid(np.linspace(a, b, 101)).all()
    v = validate(cup, Query("clip", a, b), path)
    assert v.sampled_status == "success"           # the former judge accepts it
    assert v.status == "invalid_path" and "collision" in v.reason


def arm_segments(scenario, n, rng, max_length):
    """Segments from the train queries' endpoints (in the cabinet, near boards) in random joint
    directions: 90 % up to ``max_length`` long, 10 % 3-8 times longer (most of those leave the
    manifold or hit a board; the dense check below only runs on accepted segments)."""
    ends = np.array([x for q in scenario.queries("train") for x in (q.start, q.goal)])
    starts = ends[rng.integers(len(ends), size=n)]
    direction = rng.normal(size=starts.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    length = np.where(rng.random(n) < 0.9, rng.uniform(0, 1, n), rng.uniform(3, 8, n)) * max_length
    return starts, starts + direction * length[:, None]


# door: the train endpoints lie on the handle arc, clear of the cabinet, and short moves stay
# within its 1 cm tolerance, so little is rejected there; the cup's are among the boards
@pytest.mark.parametrize("sid, max_length, min_rejected", [("cup-v1", 0.005, 5), ("door-v1", 0.002, 0)])
def test_arm_certified_never_accepts_what_a_dense_check_rejects(sid, max_length, min_rejected):
    # short segments keep the dense reference (1e-4 rad, pybullet and d_M per state) to seconds
    scenario = make_scenario(sid)
    a, b = arm_segments(scenario, 1000, np.random.default_rng(5), max_length)
    certified = np.array([not r for r in scenario.certify_segments(a, b)])
    dense = np.zeros(len(a), dtype=bool)
    dense[certified] = dense_segments_free(scenario, a[certified], b[certified])   # only accepts can be false
    assert not np.any(certified & ~dense)
    assert 0.5 * len(a) <= certified.sum() <= len(a) - min_rejected


#: Two cup configurations 0.18 mm from a board all along their segment: Bullet's persistent
#: contact manifolds used to carry a stale "penetration" into later checks of this segment.
_NEAR_A = [-0.19392311794064637, -1.600282139264355, 1.204704825058953, 0.39556993171512966,
           1.3885884249375562, 1.570796132709213]
_NEAR_B = [-0.18896880528671356, -1.6073229990000257, 1.2055207354826818, 0.4017948344040728,
           1.3936876859970704, 1.5707961687156045]


def test_arm_verdicts_do_not_depend_on_the_states_checked_before(cup):
    q = np.linspace(_NEAR_A, _NEAR_B, 9)
    in_sequence = cup.is_valid(q)
    one_by_one = [bool(make_scenario("cup-v1").is_valid(x[None])[0]) for x in q]
    assert in_sequence.tolist() == one_by_one
    a, b = np.array(_NEAR_A), np.array(_NEAR_B)
    assert cup.certify_segments(a[None], b[None]) == make_scenario("cup-v1").certify_segments(a[None], b[None])


#: A free cup segment whose pieces the sphere model's own bounds cannot all prove, so pybullet
#: is asked (found among short random moves from the train endpoints; most need no pybullet).
_ASKED_A = [0.5258377908, -0.8273161644, 1.6303518822, -0.803035717, 2.3941569707, 1.5707963276]
_ASKED_B = [0.5286939044887925, -0.8303520328996074, 1.6311449333381776, -0.8037907019210637,
            2.3942355783597162, 1.56940920241825]


def test_arm_pybullet_answers_are_kept_and_a_small_cache_changes_no_verdict(cup, monkeypatch):
    import cmpbench.scenarios.arm.motion as motion

    q = np.linspace(_ASKED_A, _ASKED_B, 9)
    certifier = motion.MotionCertifier(cup)
    first = certifier.certify(q[:-1], q[1:])
    asked = certifier.calls["exact_bounds"]
    assert asked > 0 and not any(first)       # certified, with pybullet's bounds for some pieces
    assert certifier.certify(q[:-1], q[1:]) == first and certifier.calls["exact_bounds"] == asked   # kept
    monkeypatch.setattr(motion, "CACHE_SIZE", 2)
    small = motion.MotionCertifier(cup)
    assert small.certify(q[:-1], q[1:]) == first and len(small._exact) <= 2


@pytest.mark.parametrize("sid", ["cup-v1", "dual-ur5e-box-v1"])
def test_arm_model_brackets_pybullets_bounds(sid):
    """The certifier hands a piece to pybullet only where the model's most-pybullet-could-say
    proves it, and proves it itself on the model's least-pybullet-could-say: both must bracket
    pybullet's bounds, column by column, on valid states near the boards (stored-path-like: the
    train endpoints and short random moves from them) and anywhere (box against box on the dual)."""
    import numba

    from cmpbench.scenarios.arm import collision, motion_kernel

    @numba.njit
    def bracket(qs, fb, ib, sf, si, cf, ci):
        m, c = collision.unpack(fb, ib), motion_kernel.unpack(cf, ci)
        w = collision.scratch(sf, si, m[9])
        n_j, n_t, n_m, n_split = qs.shape[1], c[5].shape[0], c[12].shape[0], int(c[14][2])
        width = motion_kernel.layout(n_j, n_t, n_m, n_split)[8]
        row, hope, low = np.empty(width), np.empty((qs.shape[0], width)), np.empty((qs.shape[0], width))
        o, a, t = np.empty((n_j, 3)), np.empty((n_j, 3)), np.empty((n_t, 4, 4))
        for i in range(qs.shape[0]):
            motion_kernel._evaluate(qs[i], row, m, w, c, o, a, t)
            motion_kernel._in_exact(row, hope[i], c, True)
            motion_kernel._in_exact(row, low[i], c, False)
        return hope, low

    sc = make_scenario(sid)
    cert, rng = sc.motion_certifier, np.random.default_rng(8)
    ends = np.array([x for q in sc.queries("train")[:40] for x in (q.start, q.goal)])
    q = np.concatenate([ends + rng.normal(scale=0.01, size=ends.shape), rng.uniform(*sc.bounds.T, (200, sc.dim))])
    q = np.ascontiguousarray(q[sc.is_valid(q)])
    motion_kernel.CALLBACKS.append(cert)
    try:
        hope, low = bracket(q, *sc.spheres.buffers, *cert.buffers)
    finally:
        motion_kernel.CALLBACKS.pop()
    exact = np.array([cert.exact_bounds(x) for x in q])
    n = exact.shape[1]
    assert len(q) >= 100 and (low[:, :n] <= exact + 1e-12).all() and (hope[:, :n] >= exact - 1e-12).all()
