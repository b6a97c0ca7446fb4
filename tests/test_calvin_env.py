"""CALVIN's env interface and layouts around the tabletop (``nlgoals_rs.calvin.CalvinEnv``), its scenes,
and the conventions the binding exposes (8-D absolute actions, the strict ``push_into_drawer`` switch)."""

import numpy as np
import pytest

import nlgoals_rs
from nlgoals_rs.calvin import CalvinEnv, quaternion_from_euler


def test_observations_and_info_are_nested_as_calvins():
    env = CalvinEnv(scene="B")
    obs = env.reset(seed=1)
    assert set(obs) == {"rgb_obs", "depth_obs", "robot_obs", "scene_obs"}
    assert obs["rgb_obs"]["rgb_static"].shape == (200, 200, 3)
    assert obs["depth_obs"]["depth_gripper"].shape == (84, 84)
    obs, reward, done, info = env.step(np.array([0.5, 0, 0, 0, 0, 0, 1.0]))
    assert (reward, done) == (0, False)
    robot = info["robot_info"]
    assert robot["tcp_pos"] == pytest.approx(obs["robot_obs"][:3])
    assert np.linalg.norm(robot["tcp_orn"]) == pytest.approx(1.0)
    scene = info["scene_info"]
    assert set(scene["movable_objects"]) == {"block_red", "block_blue", "block_pink"}
    red = scene["movable_objects"]["block_red"]
    assert red["current_pos"] == pytest.approx(obs["scene_obs"][6:9])
    assert ("table", "base_link") in red["contacts"] or ("table", "plank_link") in red["contacts"]
    assert scene["doors"]["base__drawer"]["current_state"] == pytest.approx(obs["scene_obs"][1])
    assert env.scene == "calvin_scene_B"


def test_calvins_action_forms_agree():
    a, b = CalvinEnv(cameras=False), CalvinEnv(cameras=False)
    r = a.get_obs()["robot_obs"]
    pos, euler = r[:3] + np.array([0.02, 0.0, -0.02]), r[3:6]
    for _ in range(4):
        oa = a.step((pos, euler, 1))[0]
        ob = b.step({"type": "cartesian_abs", "action": np.concatenate([pos, quaternion_from_euler(euler), [1]])})[0]
    np.testing.assert_allclose(oa["robot_obs"], ob["robot_obs"], atol=1e-9)
    with pytest.raises(ValueError, match="type"):
        a.step({"type": "teleport", "action": []})
    with pytest.raises(ValueError, match="both"):
        a.reset(robot_obs=r)


def test_quaternion_from_euler_matches_the_envs_convention():
    env = nlgoals_rs.TabletopEnv()
    r = env.observation()["robot_obs"]
    q = quaternion_from_euler(r[3:6])
    # The same target as Euler and as a quaternion moves the arm identically.
    a = env.step(np.concatenate([r[:6], [1.0]]), kind="absolute")["robot_obs"]
    env2 = nlgoals_rs.TabletopEnv()
    b = env2.step(np.concatenate([r[:3], q, [1.0]]), kind="absolute")["robot_obs"]
    np.testing.assert_allclose(a, b, atol=1e-9)
    with pytest.raises(ValueError, match="expected 7 or 8"):
        env.step(np.zeros(6), kind="absolute")


def test_scenes_are_selectable_and_named():
    assert nlgoals_rs.TabletopEnv(scene="calvin_scene_A").scene == "calvin_scene_A"
    assert nlgoals_rs.TabletopVecEnv(2, scene="c").scene == "calvin_scene_C"
    with pytest.raises(ValueError, match="scene must be one of"):
        nlgoals_rs.TabletopEnv(scene="E")


def test_task_ids_follow_calvins_task_table():
    from nlgoals.eval.chains import CALVIN_TASK_ORDER

    assert nlgoals_rs.tabletop_tasks() == list(CALVIN_TASK_ORDER)
