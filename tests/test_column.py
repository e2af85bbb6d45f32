"""The carried column's acceleration limit (rx200_opt.dynamics.Column) against physics.

Blocks of the physics world's table (density, friction, contact options) stand on a heavy plate that MuJoCo
accelerates sideways and brakes again: below the derived limit they stay put, above it they go (tip or slide).
The test knows only the derivation's inputs (width, height, friction), never its formula.
"""

import mujoco
import numpy as np
import pytest

from rx200_opt import dynamics
from rx200_opt.sim.parameters import DEFAULT_PARAMETERS as P

SIZE = 0.038


def _shake(n: int, a: float, friction: float, T: float = 0.4) -> tuple[float, float]:
    """Stack n blocks on a plate, accelerate it at a for T/2, brake at -a for T/2: the blocks' worst tilt [deg]
    and their largest shift on the plate [m]."""
    blocks = "".join(
        f'<body name="b{i}" pos="0 0 {0.06 + SIZE / 2 + i * SIZE:.4f}"><freejoint/>'
        f'<geom type="box" size="{SIZE / 2} {SIZE / 2} {SIZE / 2}" density="{P.block_density}" '
        f'friction="{friction} 0.005 0.0001" condim="{P.block_condim}"/></body>'
        for i in range(n)
    )
    xml = f"""<mujoco><option timestep="0.001" cone="elliptic" impratio="{P.impratio}" integrator="implicitfast"
      noslip_iterations="{P.noslip_iterations}"/><worldbody>
      <body name="plate" pos="0 0 0.05"><joint name="x" type="slide" axis="1 0 0"/>
        <geom type="box" size="0.1 0.1 0.01" mass="20" friction="{friction} 0.005 0.0001" condim="{P.block_condim}"/>
      </body>{blocks}</worldbody><actuator><position joint="x" kp="200000" kv="4000"/></actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=300)  # at rest on the plate
    start = [d.body(f"b{i}").xpos - d.body("plate").xpos for i in range(n)]
    tilt, t = 0.0, 0.0
    while t < T + 0.3:
        if t < T / 2:
            x = 0.5 * a * t * t
        elif t < T:
            x = a * (T / 2) ** 2 - 0.5 * a * (T - t) ** 2
        else:
            x = a * (T / 2) ** 2
        d.ctrl[0] = x
        mujoco.mj_step(m, d)
        t += m.opt.timestep
        for i in range(n):
            tilt = max(tilt, float(np.degrees(np.arccos(np.clip(d.body(f"b{i}").xmat[8], -1.0, 1.0)))))
    shift = max(float(np.linalg.norm(d.body(f"b{i}").xpos - d.body("plate").xpos - start[i])) for i in range(n))
    return tilt, shift


@pytest.mark.parametrize(
    ("n", "friction"),
    [(2, P.block_friction[0]), (1, 0.3)],  # a two-block stack tips (w / h = 0.5 < mu); one block on mu 0.3 slides
    ids=["tipping", "sliding"],
)
def test_riders_stay_below_the_derived_limit_and_go_above_it(n, friction):
    limit = dynamics.Column(width=SIZE, height=n * SIZE, friction=friction, offset=0.0, safety=1.0).acceleration_limit
    tilt, shift = _shake(n, 0.9 * limit, friction)
    assert tilt < 2.0 and shift < 2e-4
    tilt, shift = _shake(n, 1.3 * limit, friction)
    assert tilt > 20.0 or shift > 1e-3


def test_the_applied_limit_keeps_a_safety_margin():
    c = dynamics.Column(width=SIZE, height=4 * SIZE, friction=1.0)
    bare = dynamics.Column(width=SIZE, height=4 * SIZE, friction=1.0, offset=0.0, safety=1.0)
    assert c.acceleration_limit < 0.5 * bare.acceleration_limit
