"""The compiled collision core: its verdicts are coal's, it follows the scene in place, it refuses bad arrays.

The verdict comparison here covers 120,000 random and near-contact configurations in two scenes;
``benchmarks/collision.py`` runs the same comparison on 1,000,000 (``benchmarks/results/collision.md``).
"""

import numpy as np
import pytest

from rx200_opt import Block, CollisionChecker, Scene
from rx200_opt.bench.contact_samples import coal_checker, near_contact, verdicts
from rx200_opt.collision import compiled_checks as checks
from rx200_opt.collision.trig import sin_versin
from rx200_opt.errors import InputError
from rx200_opt.planning.checking import MotionChecker
from rx200_opt.scene import SMALL_BLOCK


def _scene(n: int, seed: int) -> Scene:
    rng = np.random.default_rng(seed)
    blocks = []
    while len(blocks) < n:
        i = len(blocks)
        size = SMALL_BLOCK if i % 3 == 0 else 0.038
        z = size / 2 + (0.038 if i % 5 == 1 else 0.0)  # some in the air, as on a tower
        x, y = rng.uniform(-0.35, 0.35), rng.uniform(-0.15, 0.42)
        if np.hypot(x, y) > 0.15:  # clear of the base
            blocks.append(Block(f"b{i}", (x, y, z), rng.uniform(-3, 3), size))
    return Scene(blocks)


def _compare(checker: CollisionChecker, Q: np.ndarray) -> tuple[int, int]:
    """Asserts the core's FREE and HIT verdicts are coal's; returns (rows, rows left to coal)."""
    world = checker.compiled_world()
    coal = verdicts(coal_checker(checker), Q)
    inside = np.all((Q >= checker.robot.lower) & (Q <= checker.robot.upper), axis=1)
    state = world.states(Q)
    assert not np.any((state == checks.FREE) & ~coal), "the core cleared a configuration coal finds in collision"
    assert not np.any((state == checks.HIT) & coal & inside), "the core found a contact coal does not"
    assert np.array_equal(checker.are_free(Q), coal), "the checker's verdicts are not coal's"
    return len(Q), int(np.sum(state == checks.NEAR))


@pytest.mark.parametrize(("n_blocks", "carried"), [(30, False), (12, True)])
def test_verdicts_are_coals_on_random_and_near_contact_configurations(robot, n_blocks, carried):
    """60,000 configurations a scene (30 blocks; 12 and a carried one): FREE and HIT are coal's, coal the rest."""
    scene = _scene(n_blocks, n_blocks)
    if carried:
        scene.add_block(Block("held", (0.0, 0.2, 0.019)))
        scene.attach("held", np.eye(4))
    checker = CollisionChecker(robot, scene, margin=0.005)
    rng = np.random.default_rng(n_blocks)
    Q = np.vstack([robot.random_configurations(30_000, rng=rng), near_contact(coal_checker(checker), 30_000, rng)])
    rows, near = _compare(checker, Q)
    assert near < 0.2 * rows  # about a quarter of the near-contact half (within 2e-4 rad of contact)


def test_scene_changes_reach_the_compiled_world_in_place(robot):
    """A block moved, removed, picked up and set down: the same world object, its verdicts still coal's."""
    scene = _scene(8, 3)
    checker = CollisionChecker(robot, scene)
    world = checker.compiled_world()
    Q = robot.random_configurations(3000, rng=4)
    for step in range(4):
        if step == 1:
            scene.move_block("b0", (0.0, 0.25, 0.019), 0.3)
        elif step == 2:
            scene.remove_block("b1")
            scene.attach("b2", np.linalg.solve(robot.fk(Q[0]), scene.block("b2").pose))
        elif step == 3:
            scene.detach((0.1, 0.3, 0.019), 0.0)
        _compare(checker, Q)
        assert checker.compiled_world() is world


def test_a_block_of_a_new_size_rebuilds_the_world(robot):
    """A block of a size never seen grows the geometry model: a new world, its verdicts coal's."""
    scene = _scene(4, 5)
    checker = CollisionChecker(robot, scene)
    world = checker.compiled_world()
    scene.add_block(Block("odd", (0.0, 0.22, 0.03), 0.0, 0.06))
    assert checker.compiled_world() is not world
    _compare(checker, robot.random_configurations(2000, rng=6))


def test_edges_and_walks_decide_as_every_sample_does(robot):
    """A certified edge is free exactly when every sample is (coal); a walk stops at the first blocked sample."""
    checker = CollisionChecker(robot, _scene(20, 7))
    coal = coal_checker(checker)
    world = checker.compiled_world()
    exact = MotionChecker(coal, 0.005)
    rng = np.random.default_rng(8)
    agree = 0
    for _ in range(150):
        q0 = rng.uniform(robot.lower, robot.upper)
        if not coal.is_free(q0):
            continue
        q1 = q0 + rng.uniform(-0.6, 0.6, 5)
        q1 = np.clip(q1, robot.lower, robot.upper)
        n = max(1, int(np.ceil(np.linalg.norm(q1 - q0) / 0.005 - 1e-9)))
        k, _, state = world.edge(q0, q1, n, 1, stop_at_any=True)
        free_samples = exact.edge_is_free(q0, q1)
        assert (k > n) == free_samples or state == checks.NEAR
        nodes, _, _ = world.walk(q0, q1, 0.1, 0.005)
        assert nodes == len(exact.advance(q0, q1, 0.1)) or state == checks.NEAR
        agree += 1
    assert agree > 50


class _SamplesOnly:
    """A checker with ``are_free`` alone: the motion checks then hand every sample over."""

    def __init__(self, checker: CollisionChecker) -> None:
        self.are_free, self.robot = checker.are_free, checker.robot


def test_a_certified_path_check_decides_and_counts_as_every_sample_does(robot):
    """Polylines, free, blocked and grazing: the same verdict, first bad segment and check count as sample by sample."""
    checker = CollisionChecker(robot, _scene(30, 11))
    coal = coal_checker(checker)
    rng = np.random.default_rng(12)
    starts = np.vstack([robot.random_configurations(40, rng=rng), near_contact(coal, 40, rng)])
    blocked = 0
    for q0 in starts:
        W = np.vstack([q0, np.clip(q0 + np.cumsum(rng.uniform(-0.3, 0.3, (3, 5)), axis=0), robot.lower, robot.upper)])
        certified, every = MotionChecker(checker, 0.005), MotionChecker(_SamplesOnly(checker), 0.005)
        assert certified.path_is_free(W) == every.path_is_free(W) == MotionChecker(coal, 0.005).path_is_free(W)
        assert certified.checks == every.checks
        blocked += not every.path_is_free(W)[0]
    assert 20 < blocked < len(starts) - 20  # both outcomes well represented


def test_the_world_refuses_arrays_of_the_wrong_shape_or_not_finite(robot):
    """NaN, inf, a wrong shape: an InputError before any kernel reads them."""
    world = CollisionChecker(robot, _scene(3, 9)).compiled_world()
    for bad in (np.full(5, np.nan), np.zeros(4), np.zeros((2, 5))):
        with pytest.raises(InputError):
            world.state(bad)
    with pytest.raises(InputError):
        world.states(np.zeros((3, 4)))
    with pytest.raises(InputError):
        world.states(np.array([[0.0, 0.0, np.inf, 0.0, 0.0]]))
    with pytest.raises(InputError):
        world.edge(np.zeros(5), np.full(5, np.nan), 10)
    with pytest.raises(InputError):
        world.edge(np.zeros(5), np.zeros(5), 0)
    with pytest.raises(InputError):
        world.set_active(np.ones(3, dtype=bool))
    with pytest.raises(InputError):
        world.path_first_blocked(np.zeros((3, 5)), np.array([3]))
    with pytest.raises(InputError):
        world.path_first_blocked(np.array([np.zeros(5), np.full(5, np.nan)]), np.array([3]))


def test_the_kinematics_sine_and_versine_are_libms_to_a_few_units_in_the_last_place():
    """Joint angles in and far beyond the limits, quadrant edges included: sin and 1 - cos within 4.5e-16."""
    rng = np.random.default_rng(13)
    quarter = np.pi / 2 * np.arange(-8, 9)
    x = np.concatenate([rng.uniform(-7.0, 7.0, 20_000), quarter, np.nextafter(quarter, 9.0)])
    x = np.concatenate([x, rng.uniform(-1e5, 1e5, 500)])
    got = np.array([sin_versin(float(v)) for v in x])
    assert np.all(np.abs(got[:, 0] - np.sin(x)) <= 4.5e-16)
    assert np.all(np.abs(got[:, 1] - (1.0 - np.cos(x))) <= 4.5e-16)
