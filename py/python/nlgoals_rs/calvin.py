"""The tabletop as CALVIN's env (``calvin_env``'s ``PlayTableSimEnv``), for CALVIN's own client code.

:class:`CalvinEnv` wraps :class:`nlgoals_rs.TabletopEnv` so that code written against CALVIN's env
runs unchanged, including CALVIN's ``evaluate_policy`` and its ``Tasks`` oracle:

- **Construction.** It takes ``PlayTableSimEnv``'s keyword arguments, so a hydra config (a
  dataset's ``.hydra/merged_config.yaml``, CALVIN's ``get_env``) can name
  ``nlgoals_rs.calvin.CalvinEnv`` as its ``env._target_``. The scene comes from ``scene_cfg``'s desk
  file, the cameras from ``cameras``. Settings this env cannot honour (a GUI, VR, other rates,
  quaternion observations, other camera sizes) raise ``ValueError`` naming the setting.
- **Observations.** ``rgb_obs`` / ``depth_obs`` beside ``robot_obs`` (15, Euler) and ``scene_obs``
  (24).
- **``info``.** CALVIN's layout exactly: ``robot_info`` with ``uid``, ``tcp_orn`` as Euler angles
  and ``contacts``; ``scene_info`` with ``fixed_objects`` (the desk's ``uid`` and the link ids of
  ``calvin_table_*.urdf``), ``movable_objects`` (each block's ``uid``), ``doors``, ``buttons``,
  ``switches``, ``lights``. Body ids are those CALVIN's PyBullet assigns in its load order
  (:data:`UIDS`).
- **Contacts.** PyBullet-shaped 14-tuples, ``(flag, bodyA, bodyB, linkA, linkB, posA, posB, normal,
  distance, force, friction1, dir1, friction2, dir2)``, one per touching (body, link) pair rather
  than one per contact point. The oracle reads only ``bodyB`` and ``linkB``. The contact geometry
  (positions, normal, distance, forces) is not modelled and is NaN. ``linkA`` is the object's own
  link; for the robot's contacts with the desk or the ground it is not tracked and is -1.
- **Actions.** CALVIN's forms: a 7-vector (relative), a 3-sequence ``(pos, orn, gripper)`` with
  Euler or quaternion ``orn`` (absolute; CALVIN's wrapper passes ``np.split``'s list of three
  arrays), or ``{"type": ..., "action": ...}``. The gripper command must be -1 or 1, as CALVIN
  asserts.
- **Resets.** ``reset(robot_obs=None, scene_obs=None)`` resets each part on its own, as CALVIN's
  does. A missing ``scene_obs`` gives CALVIN's initial articulations (doors, drawer, button and
  switch at 0, lights off) with blocks placed by a sampled start. A missing ``robot_obs`` gives the
  initial arm with the fingers open. The gripper command is kept across resets (CALVIN's robot
  keeps ``gripper_action``); ``robot_obs``' last entry is ignored.

The flat layout of ``TabletopEnv`` stays the toolkit's own.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from nlgoals_rs._native import TabletopEnv

#: Body ids as CALVIN's PyBullet assigns them, in its load order: the robot, a visual-only base
#: cylinder (``Robot.add_base_cylinder``), the blocks in the scene file's order, the desk, the plane.
UIDS = {"robot": 0, "base_cylinder": 1, "block_red": 2, "block_blue": 3, "block_pink": 4, "table": 5, "plane": 6}
#: The desk's link ids: PyBullet's joint order of ``calvin_table_{A,B,C,D}.urdf`` (the same in all
#: four), ``base_link`` -1.
TABLE_LINKS = {
    "base_link": -1,
    "button_link": 0,
    "switch_link": 1,
    "slide_link": 2,
    "drawer_link": 3,
    "led_link": 4,
    "light_link": 5,
    "plank_link": 6,
}
#: The two cameras this env renders, with the only size each renders at.
CAMERA_SIZES = {"static": (200, 200), "gripper": (84, 84)}
#: ``PlayTableSimEnv``'s simulation and control rates, the only ones this env runs at.
BULLET_TIME_STEP, CONTROL_FREQ = 240.0, 30
#: The initial arm (``calvin_scene_*.yaml``'s ``robot_initial_joint_positions``), fingers open.
INITIAL_JOINTS = (-1.21779206, 1.03987646, 2.11978261, -2.34205014, -0.87015947, 1.64119353, 0.55344866)
OPEN_WIDTH = 0.08
_NAN3 = (float("nan"),) * 3


def quaternion_from_euler(euler: Sequence[float]) -> np.ndarray:
    """PyBullet's ``getQuaternionFromEuler``: (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    roll, pitch, yaw = (float(a) / 2 for a in euler)
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def contact_tuple(body_a: int, link_a: int, body_b: int, link_b: int) -> tuple:
    """A PyBullet ``getContactPoints`` entry for a touching pair, its geometry unknown (NaN)."""
    nan = float("nan")
    return (0, body_a, body_b, link_a, link_b, _NAN3, _NAN3, _NAN3, nan, nan, nan, _NAN3, nan, _NAN3)


def _part_ids(body: str, link) -> tuple[int, int]:
    """Our ``(body, link)`` contact partner as CALVIN's ``(uid, link id)``."""
    if body == "robot":
        return UIDS["robot"], int(link)
    if body == "table":
        return UIDS["table"], TABLE_LINKS[link]
    return UIDS[body], -1


def _scene_letter(scene_cfg: Mapping | None, scene: str | None) -> str:
    if scene_cfg is None:
        return scene or "D"
    try:
        desk = scene_cfg["objects"]["fixed_objects"]["table"]["file"]
    except (KeyError, TypeError):
        raise ValueError("scene_cfg: no objects.fixed_objects.table.file (the desk's URDF)") from None
    m = re.search(r"calvin_table_([ABCD])\b", str(desk))
    if m is None:
        raise ValueError(f"scene_cfg: objects.fixed_objects.table.file {desk!r} is not one of calvin_table_{{A,B,C,D}}")
    return m.group(1)


def _camera_names(cameras) -> tuple[str, ...]:
    """The cameras to observe, from ``cameras``: a bool (both or none), or CALVIN's mapping of
    camera configs (any of "static" and "gripper", at their sizes)."""
    if isinstance(cameras, bool) or cameras is None:
        return tuple(CAMERA_SIZES) if cameras else ()
    if not isinstance(cameras, Mapping):
        raise ValueError(f"cameras: expected a bool or a mapping of camera configs, got {type(cameras).__name__}")
    names = []
    for key, cfg in cameras.items():
        name = cfg.get("name", key) if isinstance(cfg, Mapping) else key
        if name not in CAMERA_SIZES:
            raise ValueError(f"cameras.{key}: this env renders only {sorted(CAMERA_SIZES)}, not {name!r}")
        if isinstance(cfg, Mapping) and "width" in cfg and (cfg["width"], cfg.get("height")) != CAMERA_SIZES[name]:
            w, h = CAMERA_SIZES[name]
            raise ValueError(f"cameras.{key}: renders at {w}x{h}, not {cfg['width']}x{cfg.get('height')}")
        names.append(name)
    return tuple(c for c in CAMERA_SIZES if c in names)


def _check_robot(robot_cfg: Mapping | None) -> None:
    if robot_cfg is None:
        return
    fixed = {"euler_obs": True, "use_target_pose": True, "magic_scaling_factor_pos": 1, "magic_scaling_factor_orn": 1}
    for key, want in fixed.items():
        if key in robot_cfg and robot_cfg[key] != want:
            raise ValueError(f"robot_cfg.{key}: this env runs with {want!r}, got {robot_cfg[key]!r}")


def gripper_command(value: Any) -> int:
    """CALVIN's gripper command: -1 (close) or 1 (open), as a number or a one-element array."""
    g = np.ravel(np.asarray(value, dtype=np.float64))
    if g.shape != (1,) or g[0] not in (-1.0, 1.0):
        raise ValueError(f"gripper command must be -1 or 1 (CALVIN asserts it), got {value!r}")
    return int(g[0])


class CalvinEnv:
    """The tabletop behind CALVIN's ``PlayTableSimEnv`` interface (see the module docstring).

    ``scene`` ("A"-"D") and ``cameras`` (bool) are the short forms; ``scene_cfg`` and ``cameras`` as
    CALVIN's configs are the hydra forms. The other arguments are ``PlayTableSimEnv``'s."""

    def __init__(
        self,
        scene: str | None = None,
        cameras: Any = True,
        *,
        robot_cfg: Mapping | None = None,
        scene_cfg: Mapping | None = None,
        seed: int = 0,
        use_vr: bool = False,
        bullet_time_step: float = BULLET_TIME_STEP,
        show_gui: bool = False,
        use_scene_info: bool = True,
        use_egl: bool = False,
        control_freq: int = CONTROL_FREQ,
    ) -> None:
        if use_vr:
            raise ValueError("use_vr: this env has no VR input")
        if show_gui:
            raise ValueError("show_gui: this env has no GUI (render(mode='rgb_array') gives the static camera)")
        if float(bullet_time_step) != BULLET_TIME_STEP or int(control_freq) != CONTROL_FREQ:
            raise ValueError(
                f"bullet_time_step/control_freq: this env runs at {BULLET_TIME_STEP:g}/{CONTROL_FREQ}, "
                f"got {bullet_time_step}/{control_freq}"
            )
        _check_robot(robot_cfg)
        del use_egl  # rendering is on the CPU whatever this says
        self.use_scene_info = bool(use_scene_info)
        self.cameras = _camera_names(cameras)
        self.env = TabletopEnv(cameras=bool(self.cameras), scene=_scene_letter(scene_cfg, scene))
        self._seeds = np.random.SeedSequence(int(seed))
        self.gripper_action = 1  # CALVIN's robot starts with the gripper command open
        self._obs = self.env.observation()

    @property
    def scene(self) -> str:
        """CALVIN's name of the scene, e.g. ``calvin_scene_D``."""
        return self.env.scene

    def seed(self, seed: int | None = None) -> list[int]:
        """Reseed the stream that places blocks on a reset without ``scene_obs``."""
        seed = 0 if seed is None else int(seed)
        self._seeds = np.random.SeedSequence(seed)
        return [seed]

    def _sampled_start(self, seed: int | None) -> np.ndarray:
        if seed is None:
            seed = int(self._seeds.spawn(1)[0].generate_state(1, np.uint64)[0] >> np.uint64(1))
        return self.env.reset(seed)["scene_obs"]

    def reset(self, robot_obs: Any = None, scene_obs: Any = None, seed: int | None = None) -> dict[str, Any]:
        """CALVIN's reset: each of the scene and the robot to its vector, or to its initial state
        where it is not given (see the module docstring); ``seed`` fixes the blocks' placement then."""
        if scene_obs is None:
            scene = np.array(self._sampled_start(seed), dtype=np.float64)
            scene[:6] = 0.0  # CALVIN's initial articulations: everything closed and off
        else:
            scene = np.asarray(scene_obs, dtype=np.float64)
        if robot_obs is None:
            robot = np.zeros(15)
            robot[6], robot[7:14] = OPEN_WIDTH, INITIAL_JOINTS
        else:
            robot = np.array(robot_obs, dtype=np.float64)
            if robot.shape != (15,):
                raise ValueError(f"robot_obs: expected 15 entries (Euler layout), got shape {robot.shape}")
        robot[14] = self.gripper_action
        self._obs = self.env.reset_to_state(robot, scene)
        return self.get_obs()

    def step(self, action: Any) -> tuple[dict[str, Any], int, bool, dict[str, Any]]:
        """One control step with CALVIN's action forms (see the module docstring); returns
        (obs, 0, False, info) as CALVIN's env does."""
        values, kind = self._parse(action)
        self.gripper_action = int(values[-1])
        self._obs = self.env.step(values, kind=kind)
        return self.get_obs(), 0, False, self.get_info()

    @staticmethod
    def _parse(action: Any) -> tuple[np.ndarray, str]:
        if isinstance(action, Mapping):
            return CalvinEnv._parse_typed(action)
        if isinstance(action, (list, tuple)) and len(action) == 3:
            pos, orn = (np.ravel(np.asarray(a, dtype=np.float64)) for a in action[:2])
            gripper = action[2]
            if pos.shape != (3,) or orn.shape not in ((3,), (4,)):
                raise ValueError(
                    f"action: (pos, orn, gripper) needs pos of 3 and orn of 3 (Euler) or 4 (quaternion), "
                    f"got {pos.shape[0]} and {orn.shape[0]}"
                )
            return np.concatenate([pos, orn, [gripper_command(gripper)]]), "absolute"
        values = np.asarray(action, dtype=np.float64)
        if values.shape != (7,):
            raise ValueError(
                f"action: expected a relative 7-vector, (pos, orn, gripper) or a typed dict, got shape {values.shape}"
            )
        values = values.copy()
        values[6] = gripper_command(values[6])
        return values, "relative"

    @staticmethod
    def _parse_typed(action: Mapping) -> tuple[np.ndarray, str]:
        kinds = {"cartesian_rel": (7,), "cartesian_abs": (3, 7, 8), "joint_rel": (8,), "joint_abs": (8,)}
        kind = action.get("type")
        if kind not in kinds:
            raise ValueError(f"action['type'] must be one of {sorted(kinds)}, got {kind!r}")
        if kind == "cartesian_abs" and len(action["action"]) == 3:
            return CalvinEnv._parse(tuple(action["action"]))
        values = np.array(action["action"], dtype=np.float64).ravel()
        if len(values) not in kinds[kind]:
            raise ValueError(f"action['action'] of a {kind} action has {kinds[kind]} entries, got {len(values)}")
        # CALVIN casts the joint kinds' gripper with int() before asserting -1 or 1.
        values[-1] = gripper_command(int(values[-1]) if kind.startswith("joint") else values[-1])
        name = {"cartesian_rel": "relative", "cartesian_abs": "absolute"}.get(kind)
        return values, name or ("joint_relative" if kind == "joint_rel" else "joint_absolute")

    def get_camera_obs(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``(rgb_obs, depth_obs)``, keyed ``rgb_static`` ... ``depth_gripper`` (empty without cameras)."""
        rgb = {f"rgb_{c}": self._obs[f"rgb_{c}"] for c in self.cameras}
        depth = {f"depth_{c}": self._obs[f"depth_{c}"] for c in self.cameras}
        return rgb, depth

    def get_state_obs(self) -> dict[str, np.ndarray]:
        """``{"robot_obs": (15,), "scene_obs": (24,)}``."""
        return {"robot_obs": self._obs["robot_obs"], "scene_obs": self._obs["scene_obs"]}

    def get_obs(self) -> dict[str, Any]:
        """The current observation in CALVIN's layout."""
        rgb, depth = self.get_camera_obs()
        return {"rgb_obs": rgb, "depth_obs": depth, **self.get_state_obs()}

    def render(self, mode: str = "rgb_array") -> np.ndarray:
        """The static camera's frame (``mode="rgb_array"``; there is no window for "human")."""
        if mode != "rgb_array":
            raise ValueError(f"render: only mode='rgb_array' (no GUI), got {mode!r}")
        return self.env.render_cameras()["rgb_static"]

    def get_info(self) -> dict[str, Any]:
        """CALVIN's ``info``: ``robot_info`` and (with ``use_scene_info``) ``scene_info``."""
        robot = self._obs["robot_obs"]
        ours = self.env.snapshot().scene_info()
        robot_uid = UIDS["robot"]
        # The robot link touching each block, from the block's side of the contact.
        robot_link = {
            name: int(link)
            for name, obj in ours["movable_objects"].items()
            for body, link in obj["contacts"]
            if body == "robot"
        }
        robot_contacts = []
        for body, link in ours["robot_contacts"]:
            uid, link_id = _part_ids(body, link)
            robot_contacts.append(contact_tuple(robot_uid, robot_link.get(body, -1), uid, link_id))
        robot_info = {
            "tcp_pos": tuple(float(x) for x in robot[0:3]),
            "tcp_orn": tuple(float(x) for x in robot[3:6]),
            "gripper_opening_width": float(robot[6]),
            "arm_joint_states": [float(x) for x in robot[7:14]],
            "gripper_action": self.gripper_action,
            "uid": robot_uid,
            "contacts": tuple(robot_contacts),
        }
        info: dict[str, Any] = {"robot_info": robot_info}
        if self.use_scene_info:
            info["scene_info"] = self._scene_info(ours)
        return info

    def get_scene_info(self) -> dict[str, Any]:
        """CALVIN's ``scene_info`` alone."""
        return self._scene_info(self.env.snapshot().scene_info())

    @staticmethod
    def _scene_info(ours: dict) -> dict[str, Any]:
        movable, desk_contacts = {}, []
        for name, obj in ours["movable_objects"].items():
            uid = UIDS[name]
            contacts = []
            for body, link in obj["contacts"]:
                other, link_id = _part_ids(body, link)
                contacts.append(contact_tuple(uid, -1, other, link_id))
                if body == "table":
                    desk_contacts.append(contact_tuple(UIDS["table"], link_id, uid, -1))
            movable[name] = {
                "current_pos": tuple(obj["current_pos"]),
                "current_orn": tuple(obj["current_orn"]),
                "current_lin_vel": tuple(obj["current_lin_vel"]),
                "current_ang_vel": tuple(obj["current_ang_vel"]),
                "contacts": tuple(contacts),
                "uid": uid,
            }
        for body, link in ours["robot_contacts"]:
            if body == "table":
                desk_contacts.append(contact_tuple(UIDS["table"], TABLE_LINKS[link], UIDS["robot"], -1))
        table = {"uid": UIDS["table"], "links": dict(TABLE_LINKS), "contacts": tuple(desk_contacts)}
        return {
            "fixed_objects": {"table": table},
            "movable_objects": movable,
            "doors": ours["doors"],
            "buttons": ours["buttons"],
            "switches": ours["switches"],
            "lights": {k: {"logical_state": int(v["logical_state"])} for k, v in ours["lights"].items()},
        }

    def close(self) -> None:
        """Nothing to disconnect (CALVIN's closes its PyBullet client)."""
