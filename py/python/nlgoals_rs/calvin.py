"""The tabletop with CALVIN's env interface and layouts (``calvin_env``'s ``PlayTableSimEnv``).

``CalvinEnv`` wraps :class:`nlgoals_rs.TabletopEnv` so that code written against CALVIN's env runs
unchanged: ``reset(robot_obs=None, scene_obs=None)``, ``step(action) -> (obs, reward, done, info)``
with CALVIN's action forms, observations nested as ``rgb_obs`` / ``depth_obs`` beside ``robot_obs``
and ``scene_obs``, and ``info`` holding ``robot_info`` and ``scene_info``. The flat layout of
``TabletopEnv`` stays the toolkit's own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from nlgoals_rs._native import TabletopEnv

_RGB = ("rgb_static", "rgb_gripper")
_DEPTH = ("depth_static", "depth_gripper")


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


def calvin_observation(flat: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """A ``TabletopEnv`` observation in CALVIN's nested layout."""
    return {
        "rgb_obs": {k: flat[k] for k in _RGB if k in flat},
        "depth_obs": {k: flat[k] for k in _DEPTH if k in flat},
        "robot_obs": flat["robot_obs"],
        "scene_obs": flat["scene_obs"],
    }


class CalvinEnv:
    """The tabletop behind CALVIN's env interface; ``scene`` one of "A", "B", "C", "D"."""

    def __init__(self, scene: str = "D", cameras: bool = True) -> None:
        self.env = TabletopEnv(cameras=cameras, scene=scene)
        self._obs = self.env.observation()

    @property
    def scene(self) -> str:
        """CALVIN's name of the scene, e.g. ``calvin_scene_D``."""
        return self.env.scene

    def reset(self, robot_obs: Any = None, scene_obs: Any = None, seed: int | None = None) -> dict[str, Any]:
        """Reset to CALVIN state vectors when both are given, else to a sampled start."""
        if (robot_obs is None) != (scene_obs is None):
            raise ValueError("reset: give both robot_obs and scene_obs, or neither")
        if robot_obs is None:
            self._obs = self.env.reset(seed)
        else:
            self._obs = self.env.reset_to_state(robot_obs, scene_obs)
        return self.get_obs()

    def step(self, action: Any) -> tuple[dict[str, Any], int, bool, dict[str, Any]]:
        """One control step, with CALVIN's action forms: a 7-array (relative: Δpos, Δeuler in [-1, 1],
        gripper), a tuple ``(pos, orn, gripper)`` with Euler (3) or quaternion (4) orientation
        (absolute), or a dict ``{"type": "cartesian_rel" | "cartesian_abs" | "joint_rel" |
        "joint_abs", "action": ...}``. Returns (obs, 0, False, info) as CALVIN's env does."""
        values, kind = self._parse(action)
        self._obs = self.env.step(values, kind=kind)
        return self.get_obs(), 0, False, self.get_info()

    @staticmethod
    def _parse(action: Any) -> tuple[np.ndarray, str]:
        if isinstance(action, Mapping):
            kinds = {
                "cartesian_rel": "relative",
                "cartesian_abs": "absolute",
                "joint_rel": "joint_relative",
                "joint_abs": "joint_absolute",
            }
            if action.get("type") not in kinds:
                raise ValueError(f"action['type'] must be one of {sorted(kinds)}, got {action.get('type')!r}")
            return np.asarray(action["action"], dtype=np.float64), kinds[action["type"]]
        if isinstance(action, tuple) and len(action) == 3:
            pos, orn, gripper = action
            values = np.concatenate([np.ravel(pos), np.ravel(orn), np.ravel(gripper)]).astype(np.float64)
            return values, "absolute"
        values = np.asarray(action, dtype=np.float64)
        if values.shape != (7,):
            raise ValueError(f"action: a relative action has 7 entries, got shape {values.shape}")
        return values, "relative"

    def get_obs(self) -> dict[str, Any]:
        """The current observation in CALVIN's layout."""
        return calvin_observation(self._obs)

    def get_info(self) -> dict[str, Any]:
        """CALVIN's ``info``: ``robot_info`` and ``scene_info`` (what its task oracle reads)."""
        robot = self._obs["robot_obs"]
        scene_info = self.env.snapshot().scene_info()
        robot_info = {
            "tcp_pos": robot[0:3].copy(),
            "tcp_orn": quaternion_from_euler(robot[3:6]),
            "gripper_opening_width": float(robot[6]),
            "arm_joint_states": robot[7:14].copy(),
            "gripper_action": int(robot[14]),
            "contacts": scene_info.pop("robot_contacts"),
        }
        return {"robot_info": robot_info, "scene_info": scene_info}
