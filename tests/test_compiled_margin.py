"""The compiled core's verdicts at a wider margin: coal's at that margin, the world left as it was."""

import numpy as np
import pytest

from rx200_opt import Block, CollisionChecker, Scene
from rx200_opt.bench.contact_samples import coal_checker, near_contact, verdicts
from rx200_opt.collision.compiled_margin import FREE, HIT, NEAR, states_at
from rx200_opt.errors import InputError
from rx200_opt.timing.validation import WiderMargin


@pytest.fixture(scope="module")
def scene() -> Scene:
    rng = np.random.default_rng(7)
    blocks = [Block(f"b{i}", (rng.uniform(-0.3, 0.3), rng.uniform(0.16, 0.4), 0.019), rng.uniform(-3, 3))
              for i in range(8)]  # fmt: skip
    return Scene(blocks)


def _samples(checker: CollisionChecker, wide: CollisionChecker, n: int) -> np.ndarray:
    """Random configurations and ones near coal's boundary at the wider margin (where a wrong margin shows)."""
    rng = np.random.default_rng(3)
    robot = checker.robot
    random = rng.uniform(robot.lower, robot.upper, size=(n, robot.nq))
    return np.vstack((random, near_contact(coal_checker(wide), n, rng)))


def test_verdicts_at_a_wider_margin_are_coals_there(robot, scene):
    """FREE and HIT at margin + 6 mm are coal's verdicts at that margin; the checker's own verdicts stay."""
    checker = CollisionChecker(robot, scene)
    wide = CollisionChecker(robot, scene, margin=checker.margin + 0.006)
    Q = _samples(checker, wide, 600)
    world = checker.compiled_world()
    before = world.states(Q)
    state = states_at(world, Q, wide.margin)
    coal = verdicts(coal_checker(wide), Q)
    inside = np.all((Q >= robot.lower) & (Q <= robot.upper), axis=1)
    assert not np.any((state == FREE) & ~coal), "cleared a configuration coal finds in collision at the wider margin"
    assert not np.any((state == HIT) & coal & inside), "found a contact coal does not at the wider margin"
    assert np.sum(state == NEAR) < 0.5 * len(Q)  # the core decides most of them
    assert np.sum(state == FREE) < np.sum(before == FREE)  # the wider margin clears fewer
    assert np.array_equal(world.states(Q), before), "the world's own verdicts changed"
    # the certified check's verdicts at the wider margin are a twin checker's
    assert np.array_equal(WiderMargin(checker, wide.margin).are_free(Q), wide.are_free(Q))


def test_bad_input_is_refused(robot, scene):
    world = CollisionChecker(robot, scene).compiled_world()
    with pytest.raises(InputError):
        states_at(world, np.zeros((3, 4)), 0.01)
    with pytest.raises(InputError):
        states_at(world, np.full((2, 5), np.nan), 0.01)
    with pytest.raises(InputError):
        states_at(world, np.zeros((2, 5)), -0.01)
    with pytest.raises(InputError):
        states_at(world, np.zeros((2, 5)), float("inf"))
