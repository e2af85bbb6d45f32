"""The block world on the real arm: the :class:`~rx200_opt.sim.base.World` interface over the Dynamixel bus.

:class:`DynamixelWorld` lets the primitives, tasks 1-5 and the command line run unchanged on an RX-200:
each trajectory is streamed by :class:`~rx200_opt.hardware.arm.RX200Arm` at the control rate (the goals
sag-compensated with the project's model, as in the MuJoCo world), the guarded place is the report's rule on
the elbow's Present Current, the gripper closes in PWM mode until it stalls, and the arm's joints are what
its servos report.

``port="emulate"`` runs it on the emulator (:mod:`rx200_opt.hardware.emulator`), whose MuJoCo scene holds
the blocks (:class:`~rx200_opt.hardware.emulated_scene.EmulatedScene`). Its camera (``camera="sim"``) is the
perception stage's ``MujocoCamera`` rendering that scene (the task layer's camera belief, as in the MuJoCo
world); with the oracle perception the planning scene is kept at the emulator's truth instead, as the MuJoCo
world's oracle keeps it. The judge reads the emulator's scene. On a real arm the camera is a RealSense, which
this world does not drive yet: ``camera="realsense"`` and a real port are refused with a typed error.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable

import numpy as np
import numpy.typing as npt

from rx200_opt import dynamics, ik, servos
from rx200_opt.collision import CollisionChecker
from rx200_opt.errors import DynamicsError, IKError, InputError, TaskError
from rx200_opt.hardware.arm import GUARD_UNITS, RX200Arm
from rx200_opt.hardware.bus import DynamixelBus, StateReading
from rx200_opt.hardware.emulated_scene import EmulatedScene
from rx200_opt.hardware.emulator.device import Emulator
from rx200_opt.hardware.layout import DEFAULT_BAUD, GRIPPER_ID, radians_to_finger, to_radians
from rx200_opt.robot import FINGER_JOINTS, Robot
from rx200_opt.run_record import RunRecorder
from rx200_opt.scene import Scene
from rx200_opt.sim.base import BlockState, Execution, Grasp, GripperGeometry, Settle, carried_load
from rx200_opt.sim.detector import UPRIGHT_TILT, yaw_and_tilt
from rx200_opt.sim.judge import refuse_controller
from rx200_opt.sim.parameters import DEFAULT_PARAMETERS, SimParameters
from rx200_opt.timing import time_path

#: The cameras the world takes.
CAMERAS = ("sim", "realsense")

#: Fingers closed further than this past where they stalled on a block: it slipped out [m].
SLIP = 0.002

#: The read timeout's adapter latency on the emulated bus [s]: the SDK's default (the emulator shares the
#: machine with the controller; a loaded machine delays its replies).
LATENCY = 0.016

#: Shortest wait for the world to come to rest [s].
SETTLE_MIN = 0.2


class DynamixelWorld:
    """The RX-200 on its bus (or the emulator), behind the world interface.

    Args:
        checker: The planning collision checker on the robot and the scene (the scene is moved as the
            camera sees the blocks).
        q: The configuration to start in (5,) [rad]: the arm moves there from where it is; zeros by default.
        params: The figures the controller uses (control rate, compensation, guard units, block density).
        port: A serial port, or ``"emulate"`` to run on the emulator built from the scene.
        camera: ``"sim"`` (the emulator's scene seen from above) or ``"realsense"``.
        faults: Faults for the emulator to inject (see :mod:`rx200_opt.hardware.emulator.faults`).
        baud: The bus speed [bit/s].

    Raises:
        InputError: A bad camera, a RealSense, a simulated camera on a real arm.
        HardwareError: The port, the servos or the set-up failed (the arm is left torqued off).
    """

    physical = True

    def __init__(self, checker: CollisionChecker, q: npt.ArrayLike | None = None,
                 params: SimParameters | None = None, *, port: str = "emulate", camera: str = "sim", faults: str = "",
                 baud: int = DEFAULT_BAUD) -> None:  # fmt: skip
        if camera not in CAMERAS:
            raise InputError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
        if camera == "realsense" or port != "emulate":
            raise InputError("the dynamixel world sees the blocks through the emulator's scene only (camera 'sim', "
                             "port 'emulate'); a real arm needs the perception stage's RealSense camera, which this "
                             f"world does not drive yet (asked: port {port!r}, camera {camera!r})")  # fmt: skip
        self.oracle = True  # the planning scene kept at the emulator's scene until a camera belief says otherwise
        self.checker = checker
        self.robot: Robot = checker.robot
        self.scene: Scene = checker.scene
        self.params = DEFAULT_PARAMETERS if params is None else params
        self.rate = float(self.params.control_rate)
        self.recorder: RunRecorder | None = None
        self.clock = self.wall_time = 0.0
        self.max_tracking_error = 0.0
        self.deadline_misses = 0
        self.cycle_times: list[np.ndarray] = []
        self.tipped: list[str] = []
        self.dropped: list[str] = []
        self.log: list[str] = []
        self.gripper = GripperGeometry.from_robot(self.robot)
        self._held: str | None = None
        self._riders: tuple[str, ...] = ()
        self._payload = dynamics.Payload(0.0)
        self._T_tb: np.ndarray | None = None
        self._finger = 0.0
        q0 = np.zeros(self.robot.nq) if q is None else np.asarray(q, dtype=float)
        self.emulator = Emulator(Scene(list(self.scene.blocks.values())), robot=self.robot, params=self.params, q0=q0,
                                 hold=True, faults=faults).start()  # fmt: skip
        self.emulated = EmulatedScene(self.emulator, self.scene, self.params)
        self.arm = RX200Arm(DynamixelBus(self.emulator.port, baud, latency=LATENCY, retries=5), self.robot)
        self._t0 = time.monotonic()
        try:
            self.arm.connect().configure()
            self.arm.torque(True)
            self.arm.open_gripper(finger=self.robot.opening / 2)
            self.q = q0.copy()
            self.execute_path(np.array([self.arm.joints(), q0]), "start")
        except BaseException:
            self.close()
            raise
        self.settle()

    # ------------------------------------------------------------------ state
    @property
    def held(self) -> str | None:
        """Name of the block the fingers hold, or None (the emulator's name: the judge's)."""
        self._truth("held")
        return self._held

    @property
    def riders(self) -> tuple[str, ...]:
        """Blocks standing on the held one, lifted with it, bottom first (the judge's)."""
        self._truth("riders")
        return self._riders

    def _truth(self, what: str) -> None:
        """Refuse the controller the emulator's truth unless the world is the oracle."""
        if not self.oracle:
            refuse_controller(f"DynamixelWorld.{what}", depth=3)

    @property
    def model(self):
        """The emulator's MuJoCo model (the camera's renderer's and the judge's)."""
        return self.emulated.model

    @property
    def data(self):
        """The copy of the emulator's physics state the camera renders, refreshed after every action."""
        return self.emulated.data

    @property
    def holding(self) -> bool:
        """Whether the fingers are closed on something (the gripper stalled on a block)."""
        return self._held is not None

    def measured_q(self) -> np.ndarray:
        """The arm's joint positions as the servos report them (5,) [rad] (one sync read)."""
        return self.arm.joints()

    def carry(self, payload) -> None:
        """The payload the controller believes in the gripper, for the compensation (ignored by the oracle)."""
        if not self.oracle:
            self._payload = payload

    def knocked_over(self) -> list[str]:
        """Blocks lying tilted more than 5 degrees now (the emulator's physics: the judge's)."""
        return [s.name for s in self.block_states() if not s.held and yaw_and_tilt(s.T[:3, :3])[1] > UPRIGHT_TILT]

    @property
    def guard_threshold(self) -> float:
        """The guarded place's threshold on the elbow's effort [N m]: the report's 200 current units."""
        return self.params.guard_units * servos.joint_servo("elbow").torque_per_current_unit

    @property
    def model_stiffness(self) -> np.ndarray:
        """The joint stiffnesses (5,) [N m/rad] the controller's model uses."""
        k = self.params.model_stiffness
        return servos.stiffnesses() if k is None else np.array(k)

    @property
    def sim_time(self) -> float:
        """Wall-clock time since the world started [s] (the arm runs in real time)."""
        return time.monotonic() - self._t0

    @property
    def bus_errors(self) -> int:
        """Failed bus transfers (retried or not) so far."""
        return self.arm.bus.stats.errors

    @property
    def cycle_time_median(self) -> float:
        """Median write-plus-read time of a control tick over every motion [s]."""
        c = np.concatenate(self.cycle_times) if self.cycle_times else np.zeros(0)
        return float(np.median(c)) if len(c) else float("nan")

    def tool_pose(self, q: npt.ArrayLike | None = None) -> np.ndarray:
        """Pose of the tool frame (4, 4): the model at ``q``, or at the joints the servos report."""
        return self.robot.fk(self.arm.joints() if q is None else q)

    def block_states(self) -> list[BlockState]:
        """Every block as the emulator's physics has it (the judge's and the recorder's truth)."""
        self._truth("block_states")
        return self.emulated.states(self._in_gripper())

    def visible_blocks(self) -> list[BlockState]:
        """The blocks a camera above the board sees, as they lie (the oracle detector's input)."""
        self._truth("visible_blocks")
        return self.emulated.visible(self._in_gripper())

    def _in_gripper(self) -> set[str]:
        """The held block and its riders (none when nothing is held)."""
        return set(self._riders) | ({self._held} if self._held is not None else set())

    def rider_contacts(self, Q: npt.ArrayLike, exclude: Iterable[str] = ()) -> None:
        """No kinematic check of a carried column: the arm meets what it meets (always None)."""
        return None

    def close(self) -> None:
        """Torque off, the port closed, the emulator stopped (idempotent)."""
        if hasattr(self, "arm"):
            self.arm.close()
        self.emulator.stop()

    # ------------------------------------------------------------------ motion
    def _commands(self, Q: np.ndarray, QD: np.ndarray, QDD: np.ndarray) -> np.ndarray:
        if not self.params.compensation:
            return Q
        k = None if self.params.model_stiffness is None else np.array(self.params.model_stiffness)
        out = np.empty_like(Q)
        for i in range(len(Q)):
            try:
                out[i] = dynamics.compensate(self.robot, Q[i], self._payload, qd=QD[i], qdd=QDD[i], stiffness=k)
            except DynamicsError:
                out[i] = Q[i]
        return out

    def execute_path(self, waypoints: np.ndarray, label: str) -> Execution:
        """A straight joint-space move through ``waypoints`` (N, 5) [rad], timed within the limits (no guard)."""
        if np.abs(np.diff(waypoints, axis=0)).max() < 1e-4:
            return Execution(0.0, False, waypoints[-1].copy())
        W = np.clip(waypoints, self.robot.lower, self.robot.upper)
        return self.execute(time_path(W, method="rest", robot=self.robot), label=label)

    def execute(self, trajectory, exclude: Iterable[str] = (), guard: Callable[[np.ndarray], bool] | None = None,
                label: str = "motion", kind: str = "motion") -> Execution:  # fmt: skip
        """Stream a timed trajectory to the arm at the control rate.

        Each tick's goal is the sag-compensated pose (the project's model, the believed payload) of the
        instant the goal reaches the servos (:attr:`RX200Arm.goal_delay` after the tick's deadline). A
        ``guard`` (from :meth:`contact_guard`) is evaluated on every tick's reading; the first time it
        holds the arm holds where it is. After the last sample the goal is held until the arm is still.
        ``exclude`` is not used: contacts are the arm's own.

        Raises:
            TaskError: The held block slipped out of the fingers during the motion.
            HardwareError: A fault on the bus or a servo (the arm was held, then put in its safe state).
        """
        times, Q = trajectory.at_rate(self.rate)[:2]
        start = len(self.arm.record.state_time)
        poses: list[dict[str, np.ndarray]] = []
        rec = self.recorder

        def tick(reading: StateReading) -> bool:
            if rec is not None:
                poses.append(self.emulated.poses())
            # the guard is given the joints the servos report (this world's guard reads their currents)
            return guard is not None and guard(self.arm.joints(reading))

        # each tick's goal is the pose of the instant it reaches the servos, its wire time after the deadline
        C = self._commands(*trajectory.sample(times + self.arm.goal_delay))
        r = self.arm.play(Q, self.rate, guard=tick, commands=C)
        k_end = min(r.samples, len(Q)) - 1
        played = float(times[max(k_end, 0)])
        self.deadline_misses += r.missed
        self.cycle_times.append(r.cycle_times)
        self.max_tracking_error = max(self.max_tracking_error, r.tracking_error)
        self.q = self._stopped_at(Q[k_end], r.q_end, Q[0]) if r.stopped else np.asarray(Q[-1], dtype=float).copy()
        t0, self.clock = self.clock, self.clock + played
        if rec is not None and poses:
            self._record_motion(label, kind, t0, start, poses, r.stopped)
        self.log.append(f"{label}: {played:.3f} s{' (guard stopped)' if r.stopped else ''}, {r.missed} late ticks")
        self._check_held(label)
        self._sync_scene()
        return Execution(duration=played, stopped=r.stopped, q_end=self.q.copy())

    def _record_motion(self, label: str, kind: str, t0: float, start: int, poses: list, stopped: bool) -> None:
        recorder = self.recorder
        if recorder is None:
            return
        rec = self.arm.record
        P = np.array(rec.positions[start : start + len(poses)])
        q = to_radians(P[:, [0, 1, 3, 4, 5]])
        n = len(q)
        names = sorted(poses[0])
        recorder.motion(label, t0=t0, times=np.arange(n) / self.rate, q=q,
                             blocks={b: np.array([p[b] for p in poses[:n]]) for b in names}, stopped=stopped,
                             kind=kind)  # fmt: skip

    def _stopped_at(self, q_want: np.ndarray, meas: np.ndarray, q_start: np.ndarray) -> np.ndarray:
        """The configuration with ``q_start``'s tool orientation at ``meas``'s tool position, nearest ``q_want``."""
        T = self.robot.fk(q_start)
        T[:3, 3] = self.robot.fk(meas)[:3, 3]
        try:
            sols = ik.analytic(self.robot, T, q0=q_want)
        except IKError:
            return meas
        return min((s.q for s in sols), key=lambda q: float(np.sum((q - q_want) ** 2)))

    def contact_guard(self) -> Callable[[np.ndarray], bool]:
        """The report's place rule on the elbow's Present Current (200 units above its start), for :meth:`execute`."""
        g = self.arm.current_guard(self.params.guard_units if self.params.guard_units else GUARD_UNITS)
        return lambda _q: self.arm.last is not None and g(self.arm.last)

    def settle(self) -> float:
        """Wait until the arm and the blocks are still (at least :data:`SETTLE_MIN`); the time it took [s]."""
        t0 = time.monotonic()
        time.sleep(SETTLE_MIN)
        while time.monotonic() - t0 < self.params.settle_limit and not self.emulated.at_rest():
            time.sleep(0.02)
        self._sync_scene()
        return time.monotonic() - t0

    def _sync_scene(self) -> None:
        """As the oracle, move the planning scene's blocks to where the camera sees them; refresh the camera's copy."""
        self.emulated.refresh()
        if not self.oracle:
            return
        b = self.scene.board
        for s in self.visible_blocks():
            if s.name == self._held or s.name not in self.scene.blocks:
                continue
            yaw, _ = yaw_and_tilt(s.T[:3, :3])
            p = s.T[:3, 3]
            old = self.scene.block(s.name)
            if (
                np.linalg.norm(p - np.asarray(old.position)) > 2e-4
                or abs(math.remainder(yaw - old.yaw, math.pi / 2)) > 2e-3
            ):
                xyz = (float(np.clip(p[0], *b.x)), float(np.clip(p[1], *b.y)), float(max(p[2], s.size / 2)))
                self.scene.move_block(s.name, xyz, yaw)

    # ------------------------------------------------------------------ gripper
    def grasp(self, carry_column: bool = False) -> Grasp:
        """Close the gripper in PWM mode until it stalls on what is between the fingers.

        Returns:
            The opening where the fingers stalled (``width``) and, as the oracle, which block they hold
            (attached in the planning scene where it sits); with the camera only the opening (``block`` None).

        Raises:
            TaskError: The gripper holds a block already, or the fingers closed on nothing (opened again).
        """
        if self._held is not None:
            raise TaskError("grasp: the gripper already holds a block; release it first")
        finger = self.arm.close_gripper()
        width = 2 * finger
        name = self.emulated.pinched()
        if name is None or finger < self._closed_finger() + 1e-3:
            self.arm.open_gripper(finger=self.robot.opening / 2)
            x, y, z = self.tool_pose()[:3, 3]
            raise TaskError(f"grasp: the fingers closed on nothing at tool position ({x:.4f}, {y:.4f}, {z:.4f}) m "
                            f"(opening {width * 1e3:.1f} mm)")  # fmt: skip
        self._riders = self.emulated.column_on(name) if carry_column else ()
        self._held, self._finger = name, finger
        self.log.append(f"grasp {name}: fingers stalled at {width * 1e3:.1f} mm")
        self.emulated.refresh()
        if not self.oracle:
            return Grasp(block=None, shift=math.nan, turn=math.nan, width=width)  # what the gripper tells
        before = self.scene.block(name)
        T_block = self.emulated.poses()[name]
        self._T_tb = np.linalg.inv(self.tool_pose()) @ T_block
        self.scene.attach(name, self._T_tb)
        p = self.params
        self._payload = carried_load(self.robot, self.scene, self._riders, self.q, p.block_density,
                                     p.block_friction[0])[0]  # fmt: skip
        yaw, _ = yaw_and_tilt(T_block[:3, :3])
        shift = float(np.linalg.norm(T_block[:2, 3] - np.asarray(before.position)[:2]))
        return Grasp(block=name, shift=shift, turn=float(math.remainder(yaw - before.yaw, math.pi / 2)), width=width)

    def _closed_finger(self) -> float:
        """The finger position when closed on nothing: the URDF's lower limit of a finger joint [m]."""
        full = self.robot.full_model
        return float(full.lowerPositionLimit[full.joints[full.getJointId(FINGER_JOINTS[0])].idx_q])

    def _check_held(self, label: str) -> None:
        """A held block that slipped out closes the fingers further than where they stalled on it."""
        name = self._held
        if name is None or self.arm.last is None:
            return
        g = list(self.arm.last.ids).index(GRIPPER_ID)
        if radians_to_finger(float(to_radians(self.arm.last.position[g]))) > self._finger - SLIP:
            return
        self.dropped.append(name)
        self._let_go()
        self.arm.open_gripper(finger=self.robot.opening / 2)
        self.settle()
        raise TaskError(f"{label}: the block {name!r} slipped out of the fingers and fell")

    def _let_go(self) -> str:
        """Forget the held block; as the oracle, detach it in the planning scene where the physics has it."""
        name, carried = self._held, self.scene.carried
        if name is None:
            raise TaskError("release: the gripper holds no block to let go")
        self._held, self._riders, self._T_tb = None, (), None
        self._payload = dynamics.Payload(0.0)
        if self.oracle and carried is not None:  # the oracle's planning scene carries it
            T = self.emulated.poses()[name]
            yaw, _ = yaw_and_tilt(T[:3, :3])
            b = self.scene.board
            size = float(carried.size)
            self.scene.detach((float(np.clip(T[0, 3], *b.x)), float(np.clip(T[1, 3], *b.y)),
                               float(max(T[2, 3], size / 2))), yaw)  # fmt: skip
        return name

    def release(self) -> Settle:
        """Open the gripper to the arm model's opening and let the blocks come to rest.

        Returns:
            As the oracle, where the released block came to rest (the physics); with the camera nothing
            (``block`` None, NaN position: the camera looks instead).

        Raises:
            TaskError: The gripper holds nothing.
        """
        if self._held is None:
            raise TaskError("release: the gripper holds no block")
        z0 = float(self.emulated.poses()[self._held][2, 3])
        self.arm.open_gripper(finger=self.robot.opening / 2)
        name = self._let_go()
        self.settle()
        T = self.emulated.poses()[name]
        yaw, tilt = yaw_and_tilt(T[:3, :3])
        tipped = tilt > UPRIGHT_TILT
        if tipped:
            self.tipped.append(name)
        self.log.append(f"release {name}" + (" - TIPPED" if tipped else ""))
        if not self.oracle:
            return Settle(block=None, position=np.full(3, math.nan), yaw=math.nan, support="unknown", tipped=False,
                          drop=math.nan)  # fmt: skip
        size = self._info_size(name)
        return Settle(block=name, position=T[:3, 3].copy(), yaw=yaw, support="board" if T[2, 3] < size / 2 + 0.003
                      else "block", tipped=tipped, drop=z0 - float(T[2, 3]))  # fmt: skip

    def _info_size(self, name: str) -> float:
        return next(s.size for s in self.emulated.states() if s.name == name)
