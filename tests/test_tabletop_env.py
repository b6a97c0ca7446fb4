"""The tabletop's Python API: `TabletopEnv` (resets, observations, actions, the oracle, the experts),
`TabletopVecEnv` against single envs bit for bit, errors that name the field, and the Gymnasium
env `nlgoals/Tabletop-v0`."""

from __future__ import annotations

import contextlib
import io
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import nlgoals_rs
from nlgoals_rs import TabletopEnv, TabletopVecEnv

IMAGES = {
    "rgb_static": (np.uint8, (200, 200, 3)),
    "depth_static": (np.float32, (200, 200)),
    "rgb_gripper": (np.uint8, (84, 84, 3)),
    "depth_gripper": (np.float32, (84, 84)),
}
STATE = {"robot_obs": (np.float64, (15,)), "scene_obs": (np.float64, (24,))}
#: `scene_obs` index of the LED.
LED = 5


def assert_obs_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_task_names():
    tasks = nlgoals_rs.tabletop_tasks()
    assert len(tasks) == 34 == len(set(tasks))
    assert tasks[0] == "rotate_red_block_right" and tasks[-1] == "push_into_drawer"
    assert {"open_drawer", "turn_on_led", "turn_off_lightbulb", "stack_block"} <= set(tasks)


def test_reset_is_deterministic_per_seed():
    a, b = TabletopEnv(), TabletopEnv()
    assert_obs_equal(a.reset(seed=3), b.reset(3))
    assert a.seed == 3
    assert not np.array_equal(a.reset(seed=4)["scene_obs"], b.observation()["scene_obs"])
    # Without a seed, the next start comes from the stream the last seed started.
    b.reset(4)
    first, again = a.reset(), b.reset()
    assert_obs_equal(first, again)
    assert a.seed == b.seed != 4
    assert not np.array_equal(first["scene_obs"], a.reset(seed=4)["scene_obs"])
    # numpy ints are seeds too.
    assert_obs_equal(a.reset(np.int64(7)), b.reset(7))


def test_observation_layout():
    env = TabletopEnv()
    assert not env.cameras and env.seed is None
    obs = env.reset(seed=0)
    assert obs.keys() == STATE.keys()
    for k, (dtype, shape) in STATE.items():
        assert obs[k].dtype == dtype and obs[k].shape == shape
    r, s = obs["robot_obs"], obs["scene_obs"]
    # CALVIN's start: the TCP above the desk pointing down, gripper open, mechanisms closed, lights off.
    assert 0.5 < r[2] < 0.65 and abs(abs(r[3]) - np.pi) < 0.1 and r[14] == 1.0 and 0.07 < r[6] <= 0.081
    np.testing.assert_allclose(s[:4], 0.0, atol=1e-3)
    np.testing.assert_array_equal(s[4:6], 0.0)
    assert np.all(np.abs(s[8::6] - 0.46) < 3e-3), "every block rests on a surface"
    # Fresh arrays every call.
    again = env.observation()
    assert again["robot_obs"] is not obs["robot_obs"]
    assert_obs_equal(again, obs)

    cam = TabletopEnv(cameras=True)
    obs = cam.reset(seed=0)
    assert obs.keys() == STATE.keys() | IMAGES.keys()
    for k, (dtype, shape) in {**STATE, **IMAGES}.items():
        assert obs[k].dtype == dtype and obs[k].shape == shape, k
    assert len(np.unique(obs["rgb_static"].reshape(-1, 3), axis=0)) > 10, "the static camera sees the scene"
    assert 0.0 < obs["depth_static"].min() < obs["depth_static"].max() <= 10.0
    assert 0.0 < obs["depth_gripper"].min() <= obs["depth_gripper"].max() <= 2.0
    # render_cameras works without camera observations and agrees with them.
    env.reset(seed=0)
    frames = env.render_cameras()
    assert frames.keys() == IMAGES.keys()
    for k in IMAGES:
        np.testing.assert_array_equal(frames[k], obs[k], err_msg=k)


def test_reset_to_state_round_trip():
    env = TabletopEnv()
    env.reset(seed=5)
    for _ in range(10):
        state = env.step([0.3, -0.2, -0.5, 0.0, 0.0, 0.2, -1.0])
    robot, scene = state["robot_obs"], state["scene_obs"].copy()
    scene[1] = 0.15  # the drawer half open
    scene[LED] = 1.0
    other = TabletopEnv()
    got = other.reset_to_state(robot.tolist(), scene)  # any array-like
    # The joints are set, then reset's one physics step lets the motors take the arm's weight.
    np.testing.assert_allclose(got["robot_obs"][7:14], robot[7:14], atol=1e-4)
    np.testing.assert_allclose(got["robot_obs"][:6], robot[:6], atol=1e-4)
    assert abs(got["scene_obs"][1] - 0.15) < 1e-3 and got["scene_obs"][LED] == 1.0
    np.testing.assert_allclose(got["scene_obs"][6:], scene[6:], atol=5e-3)


@pytest.mark.parametrize(("axis", "sign"), [(0, 1.0), (1, -1.0), (2, 1.0)])
def test_relative_step_moves_the_tcp_that_way(axis, sign):
    env = TabletopEnv()
    start = env.reset(seed=1)["robot_obs"][:3]
    action = np.zeros(7)
    action[axis], action[6] = sign, 1.0
    for _ in range(3):
        tcp = env.step(action)["robot_obs"][:3]
    moved = tcp - start
    assert sign * moved[axis] > 0.04, moved  # 2 cm per step at full scale
    assert np.all(np.abs(np.delete(moved, axis)) < 0.01), moved


def test_joint_and_absolute_actions():
    env = TabletopEnv()
    q = env.reset(seed=2)["robot_obs"][7:14]
    target = q + 0.01
    # The position motors close about half the gap per step (CALVIN's PyBullet motors lag so).
    obs = env.step(np.append(target, 1.0), kind="joint_absolute")
    moved = obs["robot_obs"][7:14] - q
    assert np.all(moved > 0.003) and np.all(moved < 0.009), moved
    for _ in range(12):
        obs = env.step(np.append(target, 1.0), kind="joint_absolute")
    np.testing.assert_allclose(obs["robot_obs"][7:14], target, atol=5e-4)
    # A zero relative joint action holds the joints where they are.
    held = obs["robot_obs"][7:14]
    obs = env.step(np.append(np.zeros(7), 1.0), kind="joint_relative")
    np.testing.assert_allclose(obs["robot_obs"][7:14], held, atol=5e-4)
    tcp = obs["robot_obs"][:6]
    goal = tcp + np.array([0.01, 0.0, -0.01, 0.0, 0.0, 0.0])
    for _ in range(12):
        obs = env.step(np.append(goal, 1.0), kind="absolute")
    np.testing.assert_allclose(obs["robot_obs"][:3], goal[:3], atol=2e-3)


def test_oracle_sees_the_led_turned_on_by_the_expert():
    env = TabletopEnv()
    env.reset(seed=0)
    start = env.snapshot()
    assert "TabletopSnapshot(" in repr(start) and env.completed_tasks(start) == []
    done_at = None
    for t in range(60):
        action = env.expert_action("turn_on_led")
        assert action is not None and action.shape == (7,) and action.dtype == np.float64
        assert np.all(np.abs(action) <= 1.0)
        obs = env.step(action)
        if "turn_on_led" in env.completed_tasks(start):
            done_at = t
            break
    assert done_at is not None, "the expert turns the LED on"
    assert obs["scene_obs"][LED] == 1.0
    # The snapshot pair can also be given explicitly.
    assert "turn_on_led" in env.completed_tasks(start, env.snapshot())
    assert env.completed_tasks(env.snapshot(), start) == ["turn_off_led"]
    # Once the LED is on, the expert for turning it on cannot start.
    with pytest.raises(ValueError, match="turn_on_led"):
        env.expert_action("turn_on_led", replan=True)


def test_oracle_on_a_reset_to_state_pair():
    env = TabletopEnv()
    obs = env.reset(seed=4)
    before = env.snapshot()
    scene = obs["scene_obs"].copy()
    scene[LED] = 1.0
    scene[1] = 0.2  # the drawer pulled out 20 cm
    env.reset_to_state(obs["robot_obs"], scene)
    assert env.completed_tasks(before) == ["open_drawer", "turn_on_led"]
    assert env.completed_tasks(env.snapshot(), before) == ["close_drawer", "turn_off_led"]


def test_reset_for_task_makes_the_task_possible():
    env = TabletopEnv()
    obs = env.reset_for_task("turn_off_led", seed=3)
    assert obs["scene_obs"][LED] == 1.0 and env.seed == 3
    start = env.snapshot()
    for _ in range(60):
        action = env.expert_action("turn_off_led")
        if action is None:
            break
        env.step(action)
        if env.completed_tasks(start):
            break
    assert env.completed_tasks(start) == ["turn_off_led"]


def random_actions(n: int, steps: int, seed: int) -> np.ndarray:
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, n, 7))
    actions[..., 6] = np.where(actions[..., 6] > 0, 1.0, -1.0)
    return actions


@pytest.mark.parametrize("cameras", [False, True])
def test_vec_env_equals_single_envs(cameras):
    n, steps = 3, 4
    vec = TabletopVecEnv(n, cameras=cameras, seed=10, threads=2)
    assert len(vec) == vec.num_envs == n and vec.cameras == cameras and vec.seeds_used == [10, 11, 12]
    singles = [TabletopEnv(cameras=cameras) for _ in range(n)]
    first = [e.reset(seed=10 + i) for i, e in enumerate(singles)]

    def check(batch: dict, single: list[dict]) -> None:
        assert batch.keys() == single[0].keys()
        for k in batch:
            assert batch[k].shape == (n, *single[0][k].shape) and batch[k].dtype == single[0][k].dtype
            for i in range(n):
                np.testing.assert_array_equal(batch[k][i], single[i][k], err_msg=f"{k}[{i}]")

    check(vec.observation(), first)
    for actions in random_actions(n, steps, seed=0):
        check(vec.step(actions), [e.step(a) for e, a in zip(singles, actions, strict=True)])
    # The oracle per env: the LED turned on by a state change in env 1 only.
    since, single_since = vec.snapshots(), [e.snapshot() for e in singles]
    state = vec.observation()
    state["scene_obs"][1, LED] = 1.0
    check(
        vec.reset_to_state(state["robot_obs"], state["scene_obs"]),
        [e.reset_to_state(state["robot_obs"][i], state["scene_obs"][i]) for i, e in enumerate(singles)],
    )
    completed = vec.completed_tasks(since)
    assert completed == [e.completed_tasks(s) for e, s in zip(singles, single_since, strict=True)]
    assert completed[1] == ["turn_on_led"] and completed[0] == completed[2] == []
    # Every reset form: explicit seeds, then each env's own stream.
    check(vec.reset(seeds=[5, 6, 7]), [e.reset(seed=s) for e, s in zip(singles, [5, 6, 7], strict=True)])
    check(vec.reset(), [e.reset() for e in singles])
    assert vec.seeds_used == [e.seed for e in singles]
    state = vec.observation()
    joints = np.concatenate([state["robot_obs"][:, 7:14] + 0.02, np.ones((n, 1))], axis=1)
    check(
        vec.step(joints, kind="joint_absolute"),
        [e.step(j, kind="joint_absolute") for e, j in zip(singles, joints, strict=True)],
    )
    # Returned arrays are the caller's.
    a, b = vec.observation(), vec.observation()
    assert a["robot_obs"] is not b["robot_obs"]


def test_errors_name_the_field():
    env = TabletopEnv()
    obs = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action has 8 entries; expected 7 for kind 'relative'"):
        env.step(np.zeros(8))
    with pytest.raises(ValueError, match=r"action has 7 entries; expected 8 for kind 'joint_absolute'"):
        env.step(np.zeros(7), kind="joint_absolute")
    with pytest.raises(ValueError, match=r"action\[2\] is NaN"):
        env.step([0.0, 0.0, np.nan, 0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="kind must be 'relative'"):
        env.step(np.zeros(7), kind="velocity")
    with pytest.raises(ValueError, match="action must be 1-D"):
        env.step(np.zeros((1, 7)))
    with pytest.raises(TypeError, match="action must be an array of floats"):
        env.step("forward")
    scene = obs["scene_obs"].copy()
    scene[13] = np.inf
    with pytest.raises(ValueError, match=r"scene_obs\[13\] is inf"):
        env.reset_to_state(obs["robot_obs"], scene)
    with pytest.raises(ValueError, match="robot_obs has 14 entries; expected 15"):
        env.reset_to_state(obs["robot_obs"][:14], obs["scene_obs"])
    with pytest.raises(ValueError, match=r"seed must be in 0\.\.2\*\*64"):
        env.reset(seed=-1)
    with pytest.raises(TypeError, match="seed must be a non-negative int"):
        env.reset(seed=1.5)
    with pytest.raises(ValueError, match=r"task: unknown task .fly."):
        env.expert_action("fly")
    with pytest.raises(ValueError, match="task: unknown task"):
        env.reset_for_task("fly", seed=0)
    with pytest.raises(ValueError, match="turn_off_led: cannot start here"):
        env.expert_action("turn_off_led")  # the LED is off
    # A refused call changes nothing.
    assert_obs_equal(env.observation(), obs)

    vec = TabletopVecEnv(2, seed=0)
    before = vec.observation()
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 7\)"):
        vec.step(np.zeros((3, 7)))
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 8\)"):
        vec.step(np.zeros((2, 7)), kind="joint_relative")
    bad = np.zeros((2, 7))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"env 1 \(actions\[1\]\): action\[4\] is NaN"):
        vec.step(bad)
    assert_obs_equal(vec.observation(), before)  # no env moved
    with pytest.raises(ValueError, match="seeds has length 3, expected num_envs = 2"):
        vec.reset(seeds=[1, 2, 3])
    with pytest.raises(ValueError, match=r"seeds\[1\] must be in 0\.\.2"):
        vec.reset(seeds=[1, -2])
    with pytest.raises(ValueError, match="give seed or seeds, not both"):
        vec.reset(seed=1, seeds=[1, 2])
    with pytest.raises(ValueError, match=r"scene_obs must have shape \(2, 24\)"):
        vec.reset_to_state(before["robot_obs"], before["scene_obs"][:1])
    with pytest.raises(ValueError, match="since has length 1, expected num_envs = 2"):
        vec.completed_tasks(vec.snapshots()[:1])
    with pytest.raises(ValueError, match="num_envs must be at least 1"):
        TabletopVecEnv(0)


@pytest.mark.parametrize("cameras", [False, True])
def test_gymnasium_check_env(cameras):
    env = gym.make("nlgoals/Tabletop-v0", cameras=cameras)
    assert env.spec.max_episode_steps == 240
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (7,), np.float64)
    keys = STATE.keys() | (IMAGES.keys() if cameras else set())
    assert set(env.observation_space.spaces) == keys
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # robot_obs/scene_obs are unbounded
        check_env(env.unwrapped)


def test_gymnasium_task_reward():
    env = gym.make("nlgoals/Tabletop-v0", task="turn_on_led")
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and info == {}
    rewards = []
    for _ in range(60):
        obs, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        rewards.append(reward)
        if terminated:
            break
    assert terminated and not truncated and rewards[-1] == 1.0 and set(rewards[:-1]) <= {0.0}
    assert "turn_on_led" in info["completed_tasks"]
    # Without a task nothing is rewarded, and episodes end at the time limit.
    free = gym.make("nlgoals/Tabletop-v0")
    free.reset(seed=0)
    for t in range(240):
        _, reward, terminated, truncated, _ = free.step(np.zeros(7))
        assert reward == 0.0 and not terminated and truncated == (t == 239)
    with pytest.raises(ValueError, match=r"task: unknown task .fly."):
        gym.make("nlgoals/Tabletop-v0", task="fly")


def test_gymnasium_reset_to_state_and_render():
    env = gym.make("nlgoals/Tabletop-v0", render_mode="rgb_array").unwrapped
    obs, _ = env.reset(seed=1)
    scene = obs["scene_obs"].copy()
    scene[LED] = 1.0
    again, _ = env.reset(options={"robot_obs": obs["robot_obs"], "scene_obs": scene})
    assert again["scene_obs"][LED] == 1.0
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (200, 200, 3)
    with pytest.raises(ValueError, match="give both robot_obs and scene_obs"):
        env.reset(options={"robot_obs": obs["robot_obs"]})
