import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rx200_opt import DynamicsError, InputError, Robot, dynamics, servos

ROBOT = Robot()


def _config(seed: int) -> np.ndarray:
    # stay clear of the limits so compensated commands stay in range
    rng = np.random.default_rng(seed)
    lo, hi = ROBOT.lower * 0.6, ROBOT.upper * 0.6
    return rng.uniform(lo, hi)


def test_servo_table_matches_the_published_stall_torques():
    limits = dict(zip(servos.ARM_JOINTS, servos.torque_limits(), strict=True))
    assert limits["shoulder"] == pytest.approx(2 * 4.1)  # two XM430-W350 in parallel
    assert limits["elbow"] == pytest.approx(4.1)
    assert limits["wrist_angle"] == pytest.approx(1.5)
    # the XM430's P loop saturates at 12.4 degrees of error (885 PWM at 800/128 per unit)
    assert np.degrees(servos.SERVO_MODELS["XM430-W350"].saturation_error) == pytest.approx(12.45, abs=0.01)


def test_gravity_with_payload_is_the_arm_plus_the_payload_weight_through_the_jacobian():
    q = _config(1)
    m = 0.1
    J = ROBOT.jacobian(q)
    expected = ROBOT.gravity(q) + m * 9.81 * J[2]  # Pinocchio's default gravity is 9.81
    assert np.allclose(dynamics.gravity_torques(ROBOT, q, m), expected, atol=1e-9)


def test_payload_box_inertia_matches_pinocchio_cuboid():
    p = dynamics.Payload.box(0.038, 600.0)
    Y = pin.Inertia.FromBox(p.mass, 0.038, 0.038, 0.038)
    assert p.mass == pytest.approx(600.0 * 0.038**3)
    assert np.allclose(np.array(p.inertia), Y.inertia)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), mass=st.sampled_from([0.0, 0.05, 0.1, 0.15]))
def test_the_arm_commanded_the_compensated_pose_rests_on_the_wanted_pose(seed, mass):
    q = _config(seed)
    try:
        q_cmd = dynamics.compensate(ROBOT, q, mass)
    except DynamicsError:
        pytest.skip("pose beyond the servos with this payload")
    rest = q_cmd + dynamics.sag(ROBOT, q_cmd, mass)
    assert np.allclose(rest, q, atol=1e-8)


def test_sag_is_the_spring_balance_and_droops_the_tool():
    q = np.array([0.0, 0.3, -0.2, 0.5, 0.0])
    k = servos.stiffnesses()
    s = dynamics.sag(ROBOT, q, 0.15)
    rest = q + s
    # at rest the springs hold gravity at the deflected pose
    assert np.allclose(k * (q - rest), dynamics.gravity_torques(ROBOT, rest, 0.15), atol=1e-8)
    assert ROBOT.fk(rest)[2, 3] < ROBOT.fk(q)[2, 3]  # the tool droops
    # a heavier payload droops it further, a stiffer servo less
    assert ROBOT.fk(q + dynamics.sag(ROBOT, q, 0.0))[2, 3] > ROBOT.fk(rest)[2, 3]
    stiff = q + dynamics.sag(ROBOT, q, 0.15, stiffness=2 * k)
    assert ROBOT.fk(stiff)[2, 3] > ROBOT.fk(rest)[2, 3]


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "0.1", None])
def test_bad_payload_is_rejected(bad):
    with pytest.raises(InputError, match="payload"):
        dynamics.sag(ROBOT, np.zeros(5), bad)


def test_a_payload_the_servos_cannot_hold_names_the_joint_and_limit():
    with pytest.raises(DynamicsError, match=r"wrist_angle.*limit of 1\.500 N m") as err:
        dynamics.compensate(ROBOT, np.zeros(5), 2.0)
    assert err.value.joint == "wrist_angle" and err.value.limit == pytest.approx(1.5)


def test_bad_stiffness_is_rejected():
    with pytest.raises(InputError, match="stiffness"):
        dynamics.sag(ROBOT, np.zeros(5), 0.0, stiffness=np.zeros(5))
