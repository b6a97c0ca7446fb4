"""CALVIN's env interface and layouts around the tabletop (``nlgoals_rs.calvin.CalvinEnv``), its scenes,
and the conventions the binding exposes (8-D absolute actions, the strict ``push_into_drawer`` switch)."""

import numpy as np
import pytest

import nlgoals_rs
from nlgoals_rs.calvin import INITIAL_JOINTS, UIDS, CalvinEnv, quaternion_from_euler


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
    assert robot["tcp_orn"] == pytest.approx(obs["robot_obs"][3:6])  # Euler, as CALVIN's euler_obs
    assert robot["uid"] == UIDS["robot"] and robot["gripper_action"] == 1
    scene = info["scene_info"]
    assert set(scene) == {"fixed_objects", "movable_objects", "doors", "buttons", "switches", "lights"}
    table = scene["fixed_objects"]["table"]
    assert table["uid"] == 5 and table["links"]["base_link"] == -1 and table["links"]["drawer_link"] == 3
    assert {k: v["uid"] for k, v in scene["movable_objects"].items()} == {
        "block_red": 2,
        "block_blue": 3,
        "block_pink": 4,
    }
    red = scene["movable_objects"]["block_red"]
    assert red["current_pos"] == pytest.approx(obs["scene_obs"][6:9])
    # PyBullet's contact tuples: CALVIN's oracle reads bodyB at [2] and linkB at [4].
    assert all(len(c) == 14 and c[1] == 2 for c in red["contacts"])
    assert {(c[2], c[4]) for c in red["contacts"]} & {(5, -1), (5, 6)}  # on the desk or its plank
    assert scene["doors"]["base__drawer"]["current_state"] == pytest.approx(obs["scene_obs"][1])
    assert env.scene == "calvin_scene_B"


def test_calvins_action_forms_agree_and_its_asserts_are_errors():
    a, b, c = CalvinEnv(cameras=False), CalvinEnv(cameras=False), CalvinEnv(cameras=False)
    r = a.get_obs()["robot_obs"]
    pos, euler = r[:3] + np.array([0.02, 0.0, -0.02]), r[3:6]
    for _ in range(4):
        oa = a.step((pos, euler, 1))[0]
        ob = b.step({"type": "cartesian_abs", "action": np.concatenate([pos, quaternion_from_euler(euler), [1]])})[0]
        # CALVIN's wrapper: np.split of an absolute 7-vector, the gripper binarised to an int.
        oc = c.step(np.split(np.concatenate([pos, euler, [1.0]]), [3, 6]))[0]
    np.testing.assert_allclose(oa["robot_obs"], ob["robot_obs"], atol=1e-9)
    np.testing.assert_allclose(oa["robot_obs"], oc["robot_obs"], atol=1e-9)
    with pytest.raises(ValueError, match="type"):
        a.step({"type": "teleport", "action": []})
    for g in (0.5, 0.0):  # CALVIN asserts -1 or 1; ours used to open at 0.5 and close at 0
        with pytest.raises(ValueError, match="gripper command must be -1 or 1"):
            a.step(np.array([0, 0, 0, 0, 0, 0, g]))
    with pytest.raises(ValueError, match="gripper command must be -1 or 1"):
        a.step({"type": "joint_abs", "action": np.concatenate([r[7:14], [0.5]])})
    with pytest.raises(ValueError, match="orn of 3"):
        a.step((pos, euler[:2], 1))


def test_resets_take_either_vector_alone_and_keep_the_gripper_command():
    env = CalvinEnv(cameras=False)
    env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
    robot = env.get_obs()["robot_obs"].copy()
    scene = env.reset(seed=3)["scene_obs"]
    assert env.get_obs()["robot_obs"][14] == -1  # CALVIN's robot keeps gripper_action over a reset
    assert scene[:6] == pytest.approx(np.zeros(6), abs=1e-3)  # CALVIN's initial articulations
    moved = scene.copy()
    moved[1] = 0.2  # the drawer open
    after = env.reset(scene_obs=moved)
    assert after["scene_obs"][1] == pytest.approx(0.2, abs=1e-3)
    assert after["robot_obs"][7:14] == pytest.approx(INITIAL_JOINTS, abs=1e-6)
    again = env.reset(robot_obs=robot)
    assert again["robot_obs"][7:14] == pytest.approx(robot[7:14], abs=1e-6)
    with pytest.raises(ValueError, match="robot_obs: expected 15"):
        env.reset(robot_obs=robot[:8])


def test_settings_it_cannot_honour_are_refused_by_name():
    with pytest.raises(ValueError, match="show_gui"):
        CalvinEnv(show_gui=True)
    with pytest.raises(ValueError, match=r"robot_cfg\.euler_obs"):
        CalvinEnv(robot_cfg={"euler_obs": False})
    with pytest.raises(ValueError, match=r"cameras\.tactile"):
        CalvinEnv(cameras={"tactile": {"name": "tactile", "width": 120, "height": 160}})
    with pytest.raises(ValueError, match="calvin_table_E"):
        CalvinEnv(scene_cfg={"objects": {"fixed_objects": {"table": {"file": "calvin_table_E/t.urdf"}}}})
    env = CalvinEnv(scene_cfg={"objects": {"fixed_objects": {"table": {"file": "calvin_table_C/urdf/x.urdf"}}}})
    assert env.scene == "calvin_scene_C"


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
