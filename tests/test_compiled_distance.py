"""The compiled distances with closest points: coal's distances on every pair kind, and the optimiser's rows."""

import coal
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rx200_opt import Block, CollisionChecker, Scene
from rx200_opt.collision.compiled_distance import gjk_distance

BOX, CYLINDER = 0, 1


def _shape(kind: int, rng: np.random.Generator, board: bool = False) -> tuple[coal.ShapeBase, np.ndarray]:
    if board:
        e = np.array([0.4, 0.4, 0.01])
        return coal.Box(*(2 * e)), e
    if kind == BOX:
        e = rng.uniform(0.005, 0.06, 3)
        return coal.Box(*(2 * e)), e
    r, h = rng.uniform(0.005, 0.04), rng.uniform(0.005, 0.05)
    return coal.Cylinder(r, 2 * h), np.array([r, h, 0.0])


def _outside(kind: int, R: np.ndarray, p: np.ndarray, e: np.ndarray, x: np.ndarray) -> float:
    """How far [m] the point x lies outside the shape (negative inside)."""
    local = R.T @ (x - p)
    if kind == BOX:
        return float(np.max(np.abs(local) - e))
    return max(abs(local[2]) - e[1], float(np.hypot(local[0], local[1])) - e[0])


def _coal(sa, Ta, sb, Tb, tight: bool) -> float:
    req = coal.DistanceRequest()
    if tight:  # coal run to an absolute duality gap far below its default relative tolerance
        req.gjk_tolerance, req.gjk_max_iterations = 1e-11, 1000
        req.gjk_convergence_criterion = coal.GJKConvergenceCriterion.DualityGap
        req.gjk_convergence_criterion_type = coal.GJKConvergenceCriterionType.Absolute
    return coal.distance(sa, Ta, sb, Tb, req, coal.DistanceResult())


@pytest.mark.parametrize("kinds", [(BOX, BOX), (BOX, CYLINDER), (CYLINDER, BOX), (CYLINDER, CYLINDER), "board"])
def test_certified_distances_are_coals_with_closest_points_on_the_shapes(kinds):
    """Certified: within 1e-6 m of coal's distance (run tight), closest points on their shapes; overlaps go to coal.

    Every third pair has parallel axes (faces parallel: closest points not unique, the distance is).
    Against coal at its default tolerance (what the checker uses) within 2e-6 m: coal's own error.
    """
    rng = np.random.default_rng(7 if kinds == "board" else 3 + 5 * kinds[0] + kinds[1])
    certified = overlapping = 0
    for i in range(300):
        board = kinds == "board"
        ka, kb = (BOX, int(rng.integers(0, 2))) if board else kinds
        sa, ea = _shape(ka, rng, board)
        sb, eb = _shape(kb, rng)
        Ra = np.eye(3) if board else Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        Rb = Ra.copy() if i % 3 == 0 else Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        pa = np.zeros(3) if board else rng.uniform(-0.08, 0.08, 3)
        pb = rng.uniform(-0.08, 0.08, 3) + (np.array([0.0, 0.0, 0.06]) if board else 0.0)
        Ta, Tb = coal.Transform3s(Ra, pa), coal.Transform3s(Rb, pb)
        status, out = gjk_distance(ka, Ra, pa, ea, kb, Rb, pb, eb)
        d_tight = _coal(sa, Ta, sb, Tb, tight=True)
        if d_tight < 0.0:
            overlapping += 1
            assert status == 1  # overlapping shapes are coal's
            continue
        if status != 0:
            continue
        certified += 1
        assert abs(out[0] - d_tight) < 1e-6
        assert abs(out[0] - _coal(sa, Ta, sb, Tb, tight=False)) < 2e-6
        assert abs(np.linalg.norm(out[4:7] - out[1:4]) - out[0]) < 1e-12
        assert _outside(ka, Ra, pa, ea, out[1:4]) < 1e-12 and _outside(kb, Rb, pb, eb, out[4:7]) < 1e-12
    assert certified >= 0.9 * (300 - overlapping) and certified > 100


def test_compiled_rows_are_coals_closest_rows_with_contacts(robot):
    """The grouped rows (the compiled search, coal for contacts) against coal row by row, colliding rows included.

    Per group and pair: the pair's smallest coal distance over the group's rows within 1e-5 m (coal's
    tolerance and warm start), the row returned as close; negative distances (contacts, coal's
    penetration) among them; each gradient agreeing with central differences of coal's distance
    on nine in ten (parallel faces have no unique closest points).
    """
    scene = Scene([Block(f"b{i}", (0.12 * (i - 2), 0.22 + 0.03 * (i % 2), 0.019), yaw=0.3 * i) for i in range(5)])
    checker = CollisionChecker(robot, scene)
    rng = np.random.default_rng(12)
    centre = rng.uniform(0.5 * robot.lower, 0.5 * robot.upper, size=(24, 5))
    Q = np.repeat(centre, 10, axis=0) + rng.normal(0.0, 0.02, size=(240, 5))
    groups = np.arange(240) // 10
    d, G, idx, row = checker.clearances_at(Q, 0.04, groups=groups)
    assert np.all(np.diff(row) >= 0) and (d < 0).any() and (d > 0).any()
    expected: dict[tuple[int, int], float] = {}
    for s, q in enumerate(Q):
        d1, _, idx1 = checker.clearances(q, 0.04)
        for dist, k in zip(d1, idx1, strict=True):
            key = (int(groups[s]), int(k))
            expected[key] = min(expected.get(key, np.inf), float(dist))
    got = {(int(groups[r]), int(k)): float(x) for r, k, x in zip(row, idx, d, strict=True)}
    assert got.keys() == expected.keys()
    assert max(abs(got[k] - expected[k]) for k in got) < 1e-5
    agree = checked = 0
    e = 1e-3
    for k in np.flatnonzero(d > 0.001)[:40]:
        q = Q[row[k]]

        def dist(x, pair=int(idx[k])):
            return checker.clearances(x, 1.0, [pair])[0][0]

        fd = np.array([(dist(q + e * dq) - dist(q - e * dq)) / (2 * e) for dq in np.eye(5)])
        agree += bool(np.allclose(G[k], fd, atol=3e-3))
        checked += 1
    assert checked >= 15 and agree >= 0.9 * checked


def test_compiled_rows_follow_the_scene(robot):
    """After a block moves, one is carried or excluded, the grouped rows are coal's at that moment (nothing kept)."""
    scene = Scene([Block("a", (0.05, 0.25, 0.019)), Block("b", (0.15, 0.2, 0.019))])
    checker = CollisionChecker(robot, scene)
    rng = np.random.default_rng(21)
    Q = np.repeat(rng.uniform(0.5 * robot.lower, 0.5 * robot.upper, size=(8, 5)), 8, axis=0)
    Q += rng.normal(0.0, 0.03, size=Q.shape)
    groups = np.arange(len(Q)) // 8

    def agrees() -> int:
        d, _, idx, row = checker.clearances_at(Q, 0.08, groups=groups)
        expected: dict[tuple[int, int], float] = {}
        for s, q in enumerate(Q):
            for dist, k in zip(*checker.clearances(q, 0.08)[::2], strict=True):
                key = (int(groups[s]), int(k))
                expected[key] = min(expected.get(key, np.inf), float(dist))
        got = {(int(groups[r]), int(k)): float(x) for r, k, x in zip(row, idx, d, strict=True)}
        assert got.keys() == expected.keys()
        assert max((abs(got[k] - expected[k]) for k in got), default=0.0) < 1e-5
        return len(got)

    found = [agrees()]
    scene.move_block("a", (0.0, 0.22, 0.019))
    found.append(agrees())
    with checker.excluding("b"):
        found.append(agrees())
    scene.attach("a", checker.grasp_offset(np.zeros(5), "a"))  # carried rigidly, wherever it was
    found.append(agrees())
    assert min(found) > 0
