"""Tabletop step rate: ours (rapier3d + CPU rasteriser) against a PyBullet Panda scene, in one run.

Both sides run the same control loop as CALVIN's env (spec `calvin-tabletop.md` §2.2): a relative
TCP action moves an internal target pose (2 cm / 0.05 rad per unit), IK turns it into joint
targets for position motors, then 8 physics substeps at 240 Hz (one 30 Hz control step), then the
robot and scene state are read back; with cameras, the static 200x200 (fov 10°) and the gripper
84x84 (fov 75°) RGB-D images are rendered on the CPU as well.

* PyBullet (DIRECT, one thread): `franka_panda/panda.urdf` from pybullet_data on a fixed base at
  CALVIN's pose, the finger gear constraint, the desk built from the same boxes as ours (work
  surface, legs, cabinet, shelf, LED, bulb, button plate, switch housing) with the sliding door,
  drawer, button and switch as prismatic links with CALVIN's 4 N joint friction, three 1 kg blocks
  (scene D's sizes, friction 0.7), gravity, timestep 1/240. One step = `calculateInverseKinematics`
  (null-space variant, CALVIN's limits and rest pose) + `setJointMotorControl2` for the 7 arm joints
  (force 200, maxVelocity 2, as CALVIN: `setJointMotorControlArray` has no velocity cap) and the
  2 fingers + 8 `stepSimulation` + `getLinkState` (TCP), `getJointStates`, the mechanisms' joints and
  `getBasePositionAndOrientation` of the blocks into robot_obs/scene_obs. With cameras,
  `getCameraImage(renderer=ER_TINY_RENDERER)` for both cameras (the gripper camera's pose from the
  hand link, CALVIN's offset), RGB sliced and the z-buffer turned into eye-space depth as CALVIN does.
  CALVIN's `get_info` also collects contact lists and velocities every step; that is left out here.
  The desk is boxes like ours, not CALVIN's concave desk mesh and convex-decomposed door and drawer,
  and the fingers are pybullet_data's short ones: PyBullet steps this scene faster than spec §6.2's
  replica with CALVIN's own assets (3.4 ms physics, 76.5 + 39.6 ms cameras), so the ratios here
  are the conservative ones.
* ours: `nlgoals_rs.TabletopEnv(cameras=...)`, `env.step(action, kind="relative")`, one Python call
  per step returning robot_obs/scene_obs (and the images). If the binding is missing, the script
  falls back to the criterion bench (`cargo bench -p tabletop`, its own circling action) and says so.

Both sides do the same work: from each of a few starts (ours' `reset(seed)` samples the blocks;
PyBullet's blocks are put at the same poses) the same number of steps of one seeded action
sequence, an Ornstein-Uhlenbeck walk of the target around the start pose (a few cm, a tenth of a
radian) with the gripper toggled now and then, so the IK and the contacts do real work and the
target never wanders off. The step count is sized so that PyBullet's pass takes the repeat's time;
ours repeats whole passes. Where the blocks start matters to PyBullet (blocks in the cabinet, against
the door, cost it more than blocks on the table), hence several starts. Everything is
single-threaded (RAYON_NUM_THREADS=1; PyBullet steps on one thread).

    python bench/bench_tabletop.py            # each cell: the median of 3 repeats of >= 2 s
    python bench/bench_tabletop.py --quick    # a few seconds (CI)
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import numpy as np
import pybullet as p
import pybullet_data

REPO = Path(__file__).resolve().parents[1]

# CALVIN's robot (spec §1.1, §2.1-2.2).
BASE_POS = (-0.34, -0.46, 0.24)
Q0 = [-1.21779206, 1.03987646, 2.11978261, -2.34205014, -0.87015947, 1.64119353, 0.55344866]
LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
MAX_REL_POS, MAX_REL_ORN = 0.02, 0.05
ARM = list(range(7))
FINGERS = [9, 10]  # pybullet_data's panda.urdf: panda_finger_joint1/2
HAND, TCP = 8, 11  # panda_hand, panda_grasptarget (CALVIN's long-finger URDF has a `tcp` link)
SUBSTEPS = 8

# The desk: the same boxes as crates/tabletop/src/world.rs (scene D, world frame, metres), min/max.
DESK = [
    ((-0.44, -0.18, 0.40), (0.44, 0.02, 0.44), 0.0),  # work surface
    ((-0.44, 0.02, 0.40), (-0.36, 0.16, 0.44), 0.0),
    ((0.16, 0.02, 0.40), (0.44, 0.16, 0.44), 0.0),
    ((-0.44, 0.16, 0.40), (0.44, 0.18, 0.628), 0.0),  # back wall
    ((-0.44, -0.18, 0.0), (-0.40, -0.148, 0.40), 0.0),  # legs
    ((0.40, -0.18, 0.0), (0.44, -0.148, 0.40), 0.0),
    ((-0.44, 0.148, 0.0), (-0.40, 0.18, 0.40), 0.0),
    ((0.40, 0.148, 0.0), (0.44, 0.18, 0.40), 0.0),
    ((-0.36, 0.02, 0.40), (0.16, 0.16, 0.441), 0.0),  # cabinet floor (plank)
    ((-0.44, 0.14, 0.44), (-0.36, 0.16, 0.628), 0.0),  # the blocks beside the cabinet
    ((0.16, 0.14, 0.44), (0.44, 0.16, 0.628), 0.0),
    ((-0.44, 0.128, 0.628), (0.44, 0.18, 0.648), 0.0),  # back shelf
    ((-0.20, 0.14, 0.648), (-0.04, 0.18, 0.664), 0.0),  # LED bar
    ((0.272, 0.132, 0.648), (0.328, 0.188, 0.698), 0.0),  # bulb
    ((-0.44, 0.07665, 0.4114), (-0.36, 0.12665, 0.6514), -np.pi / 6),  # their sloped fronts
    ((0.16, 0.07665, 0.4114), (0.44, 0.12665, 0.6514), -np.pi / 6),
    ((-0.16, -0.16, 0.44), (-0.08, -0.08, 0.46), 0.0),  # button plate
    ((0.24, 0.10, 0.495), (0.36, 0.113, 0.589), 0.0),  # switch housing
]
DESK_RGBA = (0.62, 0.45, 0.30, 1.0)
# Mechanisms: joint origin, world axis, range, mass, boxes (min, max, tilt about x) at joint value 0.
MECHANISMS = {
    "slide": (
        (-0.10, 0.075, 0.5353),
        (-1.0, 0.0, 0.0),
        0.28,
        1.543,
        [
            ((-0.10, 0.065, 0.425), (0.18, 0.085, 0.645), np.radians(60) - np.pi / 2),
            ((0.019, -0.033, 0.477), (0.061, 0.05, 0.55), 0.0),
        ],
    ),
    "drawer": (
        (0.18, 0.0, 0.32),
        (0.0, -1.0, 0.0),
        0.22,
        4.231,
        [
            ((-0.04, -0.20, 0.30), (0.40, 0.06, 0.32), 0.0),
            ((-0.04, -0.16, 0.32), (-0.02, 0.06, 0.395), 0.0),
            ((0.38, -0.16, 0.32), (0.40, 0.06, 0.395), 0.0),
            ((-0.02, 0.04, 0.32), (0.38, 0.06, 0.395), 0.0),
            ((-0.04, -0.20, 0.30), (0.40, -0.16, 0.395), 0.0),
            ((0.16, -0.25, 0.33), (0.20, -0.215, 0.37), 0.0),
            ((0.17, -0.215, 0.345), (0.19, -0.20, 0.355), 0.0),
        ],
    ),
    "button": (
        (-0.12, -0.12, 0.46),
        (0.0, 0.0, -1.0),
        0.02,
        0.154,
        [((-0.145, -0.145, 0.4605), (-0.095, -0.095, 0.484), 0.0)],
    ),
    "switch": (
        (0.30, 0.0609, 0.4949),
        (0.0, 0.5, 0.866),
        0.088,
        0.239,
        [((0.28, 0.045, 0.50), (0.32, 0.099, 0.532), 0.0)],
    ),
}
# Scene D's blocks (spec §1.3): size, colour, CALVIN's evaluation spot (centre, yaw).
BLOCKS = [
    ((0.056, 0.04, 0.04), (1, 0, 0, 1), (0.05, -0.12, 0.46), 1.57),
    ((0.04, 0.04, 0.04), (0, 0, 1, 1), (0.23, -0.12, 0.46), 0.0),
    ((0.08, 0.04, 0.04), (1, 0, 1, 1), (0.10, 0.08, 0.46), 1.57),
]
# Cameras (spec §3): static pose, fov (vertical), near/far; the gripper camera sits on the hand.
STATIC_EYE = (2.871459, -2.166602, 2.555160)
STATIC_TARGET = (-0.026242, -0.030233, 0.392000)
STATIC_UP = (0.404140, 0.226298, 0.886262)
STATIC = (200, 10.0, 0.01, 10.0)
GRIPPER = (84, 75.0, 0.01, 2.0)
GRIPPER_CAM_OFFSET = ((-0.1, 0.0, 0.0), p.getQuaternionFromEuler((1.3, 0.0, -1.57)))


def ou_actions(n: int, seed: int) -> np.ndarray:
    """`n` relative actions (n, 7) in [-1, 1]: the target walks around its start (OU, clipped)."""
    rng = np.random.default_rng(seed)
    scale = np.array([MAX_REL_POS] * 3 + [MAX_REL_ORN] * 3)
    # Stationary spread of the target: 5 cm in position, 0.1 rad in orientation.
    theta, sigma = 0.02, np.array([0.01] * 3 + [0.02] * 3)
    x = np.zeros(6)
    out = np.empty((n, 7))
    grip = 1.0
    for i in range(n):
        inc = -theta * x + sigma * rng.standard_normal(6)
        a = np.clip(inc / scale, -1.0, 1.0)
        x += a * scale
        if rng.random() < 1 / 40:
            grip = -grip
        out[i, :6], out[i, 6] = a, grip
    return out


def box_shapes(boxes, origin=(0.0, 0.0, 0.0)):
    """Half extents, frame positions and orientations of world boxes (min, max, tilt) in a link frame."""
    half, pos, orn = [], [], []
    for lo, hi, tilt in boxes:
        lo, hi = np.array(lo), np.array(hi)
        half.append(list((hi - lo) / 2))
        pos.append(list((hi + lo) / 2 - np.array(origin)))
        orn.append(p.getQuaternionFromEuler((tilt, 0.0, 0.0)))
    return half, pos, orn


class PyBulletTabletop:
    """The PyBullet Panda scene (see the module docstring), CALVIN's per-step work."""

    def __init__(self, cameras: bool, starts: dict | None = None):
        self.cameras = cameras
        self.cid = p.connect(p.DIRECT)
        c = self.cid
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        p.setGravity(0, 0, -9.8, physicsClientId=c)
        p.setTimeStep(1 / 240, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        p.loadURDF("plane.urdf", physicsClientId=c)
        self.robot = p.loadURDF("franka_panda/panda.urdf", BASE_POS, useFixedBase=True, physicsClientId=c)
        gear = p.createConstraint(
            self.robot,
            FINGERS[0],
            self.robot,
            FINGERS[1],
            p.JOINT_GEAR,
            [1, 0, 0],
            [0, 0, 0],
            [0, 0, 0],
            physicsClientId=c,
        )
        p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=c)
        for f in FINGERS:
            p.changeDynamics(self.robot, f, lateralFriction=1.0, spinningFriction=0.1, physicsClientId=c)
        self.desk, self.mech_joints = self._desk()
        self.blocks = []
        for k, (size, rgba, _, _) in enumerate(BLOCKS):
            half = [s / 2 for s in size]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
            uid = p.createMultiBody(1.0, col, vis, BLOCKS[k][2], physicsClientId=c)
            p.changeDynamics(uid, -1, lateralFriction=0.7, spinningFriction=0.001, physicsClientId=c)
            self.blocks.append(uid)
        # Blocks (centre, yaw) per reset seed; CALVIN's evaluation spots for any other seed.
        self.starts = starts or {}
        dof = p.computeDofCount(self.robot, physicsClientId=c)
        self.ik_limits = {
            "lowerLimits": [-7.0] * dof,
            "upperLimits": [7.0] * dof,
            "jointRanges": [7.0] * dof,
            "restPoses": [*Q0, 0.04, 0.04],
        }
        _, fov, near, far = STATIC
        self.static_view = p.computeViewMatrix(STATIC_EYE, STATIC_TARGET, STATIC_UP, physicsClientId=c)
        self.static_proj = p.computeProjectionMatrixFOV(fov, 1.0, near, far, physicsClientId=c)
        _, fov, near, far = GRIPPER
        self.gripper_proj = p.computeProjectionMatrixFOV(fov, 1.0, near, far, physicsClientId=c)
        self.reset()

    def _desk(self):
        c = self.cid
        half, pos, orn = box_shapes(DESK)
        n = len(half)
        base_col = p.createCollisionShapeArray(
            [p.GEOM_BOX] * n,
            halfExtents=half,
            collisionFramePositions=pos,
            collisionFrameOrientations=orn,
            physicsClientId=c,
        )
        base_vis = p.createVisualShapeArray(
            [p.GEOM_BOX] * n,
            halfExtents=half,
            visualFramePositions=pos,
            visualFrameOrientations=orn,
            physicsClientId=c,
        )
        links = {"mass": [], "col": [], "vis": [], "pos": [], "axis": []}
        for origin, axis, _, mass, boxes in MECHANISMS.values():
            half, pos, orn = box_shapes(boxes, origin)
            n = len(half)
            links["col"].append(
                p.createCollisionShapeArray(
                    [p.GEOM_BOX] * n,
                    halfExtents=half,
                    collisionFramePositions=pos,
                    collisionFrameOrientations=orn,
                    physicsClientId=c,
                )
            )
            links["vis"].append(
                p.createVisualShapeArray(
                    [p.GEOM_BOX] * n,
                    halfExtents=half,
                    visualFramePositions=pos,
                    visualFrameOrientations=orn,
                    physicsClientId=c,
                )
            )
            links["mass"].append(mass)
            links["pos"].append(origin)
            links["axis"].append(axis)
        m = len(MECHANISMS)
        desk = p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=base_col,
            baseVisualShapeIndex=base_vis,
            linkMasses=links["mass"],
            linkCollisionShapeIndices=links["col"],
            linkVisualShapeIndices=links["vis"],
            linkPositions=links["pos"],
            linkOrientations=[(0, 0, 0, 1)] * m,
            linkInertialFramePositions=[(0, 0, 0)] * m,
            linkInertialFrameOrientations=[(0, 0, 0, 1)] * m,
            linkParentIndices=[0] * m,
            linkJointTypes=[p.JOINT_PRISMATIC] * m,
            linkJointAxis=links["axis"],
            physicsClientId=c,
        )
        # (createVisualShapeArray takes no colours; it crashes on `rgbaColors`.)
        p.changeVisualShape(desk, -1, rgbaColor=DESK_RGBA, physicsClientId=c)
        for j, (name, (_, _, rng, _, _)) in enumerate(MECHANISMS.items()):
            p.changeVisualShape(desk, j, rgbaColor=(0.8, 0.8, 0.8, 1.0), physicsClientId=c)
            p.changeDynamics(desk, j, jointLowerLimit=0.0, jointUpperLimit=rng, physicsClientId=c)
            # CALVIN's joint friction: a 4 N velocity motor toward 0; the button springs back.
            if name == "button":
                p.setJointMotorControl2(desk, j, p.POSITION_CONTROL, targetPosition=0.0, force=4.0, physicsClientId=c)
            else:
                p.setJointMotorControl2(desk, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=4.0, physicsClientId=c)
        return desk, list(range(m))

    def reset(self, seed: int = 0) -> dict:
        """The arm at q0, mechanisms at 0, the blocks where `starts[seed]` says."""
        c = self.cid
        for j, q in zip(ARM, Q0, strict=True):
            p.resetJointState(self.robot, j, q, physicsClientId=c)
            p.setJointMotorControl2(
                self.robot, j, p.POSITION_CONTROL, targetPosition=q, force=200, maxVelocity=2, physicsClientId=c
            )
        for f in FINGERS:
            p.resetJointState(self.robot, f, 0.04, physicsClientId=c)
        for j in self.mech_joints:
            p.resetJointState(self.desk, j, 0.0, physicsClientId=c)
        blocks = self.starts.get(seed, [(pos, yaw) for _, _, pos, yaw in BLOCKS])
        for uid, (pos, yaw) in zip(self.blocks, blocks, strict=True):
            orn = p.getQuaternionFromEuler((0.0, 0.0, yaw))
            p.resetBasePositionAndOrientation(uid, pos, orn, physicsClientId=c)
            p.resetBaseVelocity(uid, (0, 0, 0), (0, 0, 0), physicsClientId=c)
        self.gripper_action = 1.0
        self._gripper(1.0)
        pos, orn = p.getLinkState(self.robot, TCP, computeForwardKinematics=True, physicsClientId=c)[:2]
        self.target_pos = np.array(pos)
        self.target_euler = np.array(p.getEulerFromQuaternion(orn))
        return {"robot_obs": self._robot_obs(), "scene_obs": self._scene_obs()}

    def _gripper(self, g: float):
        target, force = (0.04, 2.0) if g > 0 else (0.0, 200.0)
        for f in FINGERS:
            p.setJointMotorControl2(
                self.robot,
                f,
                p.POSITION_CONTROL,
                targetPosition=target,
                force=force,
                maxVelocity=1,
                physicsClientId=self.cid,
            )

    def step(self, action: np.ndarray) -> dict:
        c, r = self.cid, self.robot
        self.target_pos = self.target_pos + action[:3] * MAX_REL_POS
        self.target_euler = self.target_euler + action[3:6] * MAX_REL_ORN
        orn = p.getQuaternionFromEuler(self.target_euler)
        q = p.calculateInverseKinematics(r, TCP, self.target_pos, orn, physicsClientId=c, **self.ik_limits)
        q = np.clip(q[:7], LOWER, UPPER)
        for j in ARM:
            p.setJointMotorControl2(
                r, j, p.POSITION_CONTROL, targetPosition=q[j], force=200, maxVelocity=2, physicsClientId=c
            )
        self.gripper_action = 1.0 if action[6] > 0 else -1.0
        self._gripper(self.gripper_action)
        for _ in range(SUBSTEPS):
            p.stepSimulation(physicsClientId=c)
        obs = {"robot_obs": self._robot_obs(), "scene_obs": self._scene_obs()}
        if self.cameras:
            obs["rgb_static"], obs["depth_static"] = self._render(STATIC, self.static_view, self.static_proj)
            pos, orn = p.getLinkState(r, HAND, physicsClientId=c)[:2]
            eye, cam = p.multiplyTransforms(pos, orn, *GRIPPER_CAM_OFFSET)
            rot = np.array(p.getMatrixFromQuaternion(cam)).reshape(3, 3)
            view = p.computeViewMatrix(eye, np.array(eye) + rot[:, 1], -rot[:, 2], physicsClientId=c)
            obs["rgb_gripper"], obs["depth_gripper"] = self._render(GRIPPER, view, self.gripper_proj)
        return obs

    def _robot_obs(self) -> np.ndarray:
        c, r = self.cid, self.robot
        pos, orn = p.getLinkState(r, TCP, physicsClientId=c)[:2]
        joints = p.getJointStates(r, ARM + FINGERS, physicsClientId=c)
        width = joints[7][0] + joints[8][0]
        q = [s[0] for s in joints[:7]]
        return np.array([*pos, *p.getEulerFromQuaternion(orn), width, *q, self.gripper_action])

    def _scene_obs(self) -> np.ndarray:
        c = self.cid
        doors = [s[0] for s in p.getJointStates(self.desk, self.mech_joints, physicsClientId=c)]
        out = [*doors, 0.0, 0.0]  # the lights' logic is not modelled here
        for uid in self.blocks:
            pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=c)
            out += [*pos, *p.getEulerFromQuaternion(orn)]
        return np.array(out)

    def _render(self, cam, view, proj):
        size, _, near, far = cam
        _, _, rgba, zbuf, _ = p.getCameraImage(
            size, size, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=self.cid
        )
        rgb = np.reshape(rgba, (size, size, 4))[:, :, :3]
        zbuf = np.reshape(zbuf, (size, size))
        return rgb, far * near / (far - (far - near) * zbuf)

    def close(self):
        p.disconnect(self.cid)


class Ours:
    """`nlgoals_rs.TabletopEnv` through its Python binding."""

    def __init__(self, cameras: bool):
        import nlgoals_rs

        self.env = nlgoals_rs.TabletopEnv(cameras=cameras)

    def reset(self, seed: int = 0) -> dict:
        return self.env.reset(seed)

    def step(self, action: np.ndarray) -> dict:
        return self.env.step(action, kind="relative")

    def close(self):
        pass


def ours_available() -> bool:
    try:
        import nlgoals_rs
    except ImportError:
        return False
    return hasattr(nlgoals_rs, "TabletopEnv")


def run_segments(env, actions: np.ndarray, seeds: list[int], steps: int) -> tuple[int, float]:
    """One pass: for each seed, `reset(seed)` (untimed) then `steps` actions; (steps, seconds)."""
    elapsed = 0.0
    for seed in seeds:
        env.reset(seed)
        t0 = time.perf_counter()
        for a in actions[:steps]:
            env.step(a)
        elapsed += time.perf_counter() - t0
    return steps * len(seeds), elapsed


def timed_run(env, actions: np.ndarray, seeds: list[int], steps: int, t_rep: float) -> float:
    """Steps/s over whole passes of `run_segments` until >= `t_rep` s: the same work on every side."""
    n, elapsed = 0, 0.0
    while elapsed < t_rep:
        dn, dt = run_segments(env, actions, seeds, steps)
        n, elapsed = n + dn, elapsed + dt
    return n / elapsed


def segment_length(env, actions: np.ndarray, seeds: list[int], t_rep: float) -> int:
    """Steps per start such that one pass of `env` (the slower side) takes about `t_rep` s."""
    n, dt = run_segments(env, actions, seeds[:1], 5)  # also warms the env up
    return max(3, min(len(actions), round(t_rep / len(seeds) * n / dt)))


def cargo_bench_rates(measurement_time: float) -> dict[str, float]:
    """Steps/s of the two criterion benches (`cargo bench -p tabletop`), parsed from its report."""
    cmd = [
        "cargo",
        "bench",
        "-p",
        "tabletop",
        "--bench",
        "tabletop",
        "--",
        "--warm-up-time",
        "1",
        "--measurement-time",
        str(measurement_time),
        "--noplot",
    ]
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, env={**os.environ, "RAYON_NUM_THREADS": "1"})
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stderr[-2000:]}")
    units = {"ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}
    rates = {}
    for name, key in [("tabletop step (physics + IK)", "physics"), ("tabletop step + both cameras", "cameras")]:
        m = re.search(re.escape(name) + r"\s+time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]", out.stdout)
        if not m:
            raise RuntimeError(f"no timing for {name!r} in cargo bench output:\n{out.stdout[-2000:]}")
        rates[key] = 1.0 / (float(m.group(1)) * units[m.group(2)])
    return rates


def cpu_model() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def tracking_error(env, actions: np.ndarray) -> float:
    """Mean distance (m) of the TCP from its target (start TCP + the summed position actions)."""
    start = np.asarray(env.reset(0)["robot_obs"][:3])
    targets = start + np.cumsum(actions[:, :3] * MAX_REL_POS, axis=0)
    return float(
        np.mean([np.linalg.norm(env.step(a)["robot_obs"][:3] - t) for a, t in zip(actions, targets, strict=True)])
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short measurement windows (CI)")
    ap.add_argument("--repeats", type=int, help="repeats per cell (default 3, 1 with --quick)")
    ap.add_argument("--seconds", type=float, help="seconds per repeat (default 2, 0.4 with --quick)")
    ap.add_argument("--cargo", action="store_true", help="time ours with `cargo bench` even if the binding exists")
    args = ap.parse_args()
    repeats = args.repeats or (1 if args.quick else 3)
    t_rep = args.seconds or (0.4 if args.quick else 2.0)
    actions = ou_actions(20_000, seed=0)

    use_binding = ours_available() and not args.cargo
    seeds = list(range(2 if args.quick else 4))
    rates: dict[tuple[str, str], list[float]] = {}
    errors: dict[str, float] = {}
    steps: dict[str, int] = {}
    starts = {}
    if use_binding:
        # PyBullet's blocks start where ours samples them for each seed, so both scenes start alike.
        sampler = Ours(cameras=False)
        for seed in seeds:
            scene = sampler.reset(seed)["scene_obs"]
            starts[seed] = [(tuple(scene[6 + 6 * k : 9 + 6 * k]), float(scene[11 + 6 * k])) for k in range(3)]
    for cameras in (False, True):
        key = "cameras" if cameras else "physics"
        envs = {"pybullet": PyBulletTabletop(cameras, starts)}
        if use_binding:
            envs["ours"] = Ours(cameras)
        steps[key] = segment_length(envs["pybullet"], actions, seeds, t_rep)
        for env in envs.values():
            run_segments(env, actions, seeds[:1], 5)  # warm up
        # Repeats alternate between the sides, so a load change on the machine hits both alike.
        for _ in range(repeats):
            for side, env in envs.items():
                rates.setdefault((side, key), []).append(timed_run(env, actions, seeds, steps[key], t_rep))
        if not cameras:
            errors = {side: tracking_error(env, actions[:150]) for side, env in envs.items()}
        for env in envs.values():
            env.close()
    if not use_binding:
        for key, rate in cargo_bench_rates(measurement_time=max(1.0, t_rep * repeats)).items():
            rates[("ours", key)] = [rate]

    print(
        f"{cpu_model()}, {platform.machine()}, {os.cpu_count()} cores, one thread per side; Python "
        f"{platform.python_version()}, numpy {np.__version__}, pybullet {importlib.metadata.version('pybullet')}"
    )
    how = (
        "nlgoals_rs.TabletopEnv, one Python call per step, same actions"
        if use_binding
        else "cargo bench -p tabletop (criterion, its own circling action; PyBullet's blocks at CALVIN's evaluation"
        " spots): " + ("--cargo" if args.cargo else "no Python TabletopEnv in this build")
    )
    print(f"ours: {how}")
    print(
        f"quick={args.quick}; each cell: median of {repeats} repeats of >= {t_rep:g} s, each whole passes over"
        f" starts {seeds} x {steps['physics']} (physics) / {steps['cameras']} (cameras) steps;"
        " mean TCP distance from the target over 150 steps: "
        + ", ".join(f"{side} {e * 100:.1f} cm" for side, e in errors.items())
    )
    head = f"{'workload':32} {'PyBullet /s':>12} {'ours /s':>10} {'ratio':>8} {'target':>7}"
    print(head + "\n" + "-" * len(head))
    for key, label, target in [
        ("physics", "step: IK + 8 substeps + state", 20),
        ("cameras", "step + both RGB-D cameras", 30),
    ]:
        pb, us = (statistics.median(rates[(side, key)]) for side in ("pybullet", "ours"))
        ratio = us / pb
        print(f"{label:32} {pb:12,.1f} {us:10,.1f} {ratio:7,.1f}x {target:6}x {'met' if ratio >= target else 'MISSED'}")
    print(
        "each repeat (steps/s): "
        + "; ".join(f"{side} {key} " + "/".join(f"{r:,.1f}" for r in rs) for (side, key), rs in rates.items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
