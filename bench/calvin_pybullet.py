"""Our tabletop beside CALVIN's own PyBullet env, driven through the same actions from CALVIN's
evaluation starts.

For each of the first ``--starts`` chains of CALVIN's ``get_sequences(1000)``, both envs are reset
to the chain's start (``physical_start``: CALVIN's ``get_env_state_for_initial_condition``). Our
scripted expert plays the chain's first task on our env (closed loop, at most 360 steps), and the
relative actions it sent are replayed open loop on CALVIN's ``PlayTableSimEnv``. CALVIN's env is
built by hydra from calvin_env's own configs (``config_data_collection``, the
``panda_longer_finger`` robot the datasets were recorded with, scene D, no cameras). After every
step the script records:

- the TCP positions and orientations;
- the arm's joint angles (the IK solutions each side's controller reached);
- the finger opening;
- for each side, the step at which CALVIN's ``Tasks`` oracle (built from
  ``new_playtable_tasks.yaml``) first reports the task, each side judged on its own ``info``.

It prints the distributions and writes them to ``--out`` (JSON). CALVIN's code is taken from the
pinned checkouts ``tests/pinned_code.py`` fetches (or finds in its cache).

    .venv/bin/python bench/calvin_pybullet.py --starts 100 --out docs/results/calvin-pybullet.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import types
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

MAX_STEPS = 360


def calvin_env_and_oracle():
    """CALVIN's ``PlayTableSimEnv`` (PyBullet, DIRECT) and its ``Tasks`` oracle."""
    import pytest  # pinned_code skips through pytest; outside a test that is an exception to report
    from pinned_code import checkout

    try:
        root = checkout("mees/calvin_env")
    except pytest.skip.Exception as e:
        raise SystemExit(f"calvin_pybullet: {e}") from None
    sys.path.insert(0, str(root))
    # calvin_env imports IKfast's compiled module at load time; its robot config (use_ik_fast:
    # false) never calls it, so an empty module stands in.
    sys.modules.setdefault("ikfast_franka_panda", types.ModuleType("ikfast_franka_panda"))
    import calvin_env.envs.play_table_env as play_table_env
    import hydra
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    play_table_env.get_git_commit_hash = lambda path: "pinned"  # the checkout is no git repository
    overrides = [
        "cameras=no_cameras",
        "robot=panda_longer_finger",
        "scene=calvin_scene_D",
        "use_vr=false",
        f"data_path={root / 'data'}",
        "hydra/job_logging=default",
        "hydra/hydra_logging=default",
    ]
    with initialize_config_dir(config_dir=str(root / "conf"), version_base=None):
        cfg = compose("config_data_collection", overrides=overrides)
    env = hydra.utils.instantiate(cfg.env, show_gui=False, use_vr=False, use_scene_info=True, use_egl=False)
    oracle = hydra.utils.instantiate(OmegaConf.load(root / "conf" / "tasks" / "new_playtable_tasks.yaml"))
    return env, oracle


def rotation_angle_deg(euler_a: np.ndarray, euler_b: np.ndarray) -> np.ndarray:
    """The angle (degrees) between orientations given as PyBullet Euler angles, row by row."""
    from scipy.spatial.transform import Rotation

    a = Rotation.from_euler("xyz", euler_a)
    b = Rotation.from_euler("xyz", euler_b)
    return np.degrees((a.inv() * b).magnitude())


def run(starts: int) -> dict:
    from nlgoals.eval.chains import physical_start, sample_sequences
    from nlgoals_rs.calvin import CalvinEnv

    calvin, oracle = calvin_env_and_oracle()
    ours = CalvinEnv(cameras=False)
    rows = []
    t0 = time.perf_counter()
    for state, tasks in sample_sequences(1000)[:starts]:
        task = tasks[0]
        robot, scene = physical_start(state)
        ours.gripper_action = 1
        ours.reset(robot_obs=robot, scene_obs=scene)
        start_ours = ours.get_info()
        actions, ours_obs, ours_done = [], [], None
        for t in range(MAX_STEPS):
            a = ours.env.expert_action(task, replan=t == 0)
            if a is None:
                break
            a = np.array(a, dtype=np.float64)
            a[6] = 1.0 if a[6] > 0 else -1.0
            obs, _, _, info = ours.step(a)
            actions.append(a)
            ours_obs.append(obs["robot_obs"])
            if ours_done is None and oracle.get_task_info_for_set(start_ours, info, {task}):
                ours_done = t + 1
        calvin.robot.gripper_action = 1
        calvin.reset(robot_obs=robot, scene_obs=scene)
        start_calvin = calvin.get_info()
        calvin_obs, calvin_done = [], None
        for t, a in enumerate(actions):
            obs, _, _, info = calvin.step(a)
            calvin_obs.append(obs["robot_obs"])
            if calvin_done is None and oracle.get_task_info_for_set(start_calvin, info, {task}):
                calvin_done = t + 1
        o, c = np.array(ours_obs), np.array(calvin_obs)
        rows.append(
            {
                "task": task,
                "steps": len(actions),
                "tcp_mm": np.linalg.norm(o[:, :3] - c[:, :3], axis=1) * 1000,
                "orn_deg": rotation_angle_deg(o[:, 3:6], c[:, 3:6]),
                "joint_rad": np.abs(o[:, 7:14] - c[:, 7:14]).max(axis=1),
                "width_mm": np.abs(o[:, 6] - c[:, 6]) * 1000,
                "done": (ours_done, calvin_done),
            }
        )
    return summarise(rows, starts, time.perf_counter() - t0)


def _dist(values) -> dict:
    v = np.asarray(values, dtype=np.float64)
    return {k: float(np.percentile(v, q)) for k, q in (("median", 50), ("p90", 90), ("max", 100))}


def summarise(rows: list[dict], starts: int, seconds: float) -> dict:
    both = [r["done"] for r in rows if r["done"][0] and r["done"][1]]
    out = {
        "starts": starts,
        "steps": int(sum(r["steps"] for r in rows)),
        "seconds": seconds,
        "per_episode_max": {
            "tcp_position_mm": _dist([r["tcp_mm"].max() for r in rows]),
            "tcp_orientation_deg": _dist([r["orn_deg"].max() for r in rows]),
            "joint_rad": _dist([r["joint_rad"].max() for r in rows]),
            "finger_width_mm": _dist([r["width_mm"].max() for r in rows]),
        },
        "per_step": {
            "tcp_position_mm": _dist(np.concatenate([r["tcp_mm"] for r in rows])),
            "tcp_orientation_deg": _dist(np.concatenate([r["orn_deg"] for r in rows])),
            "joint_rad": _dist(np.concatenate([r["joint_rad"] for r in rows])),
            "finger_width_mm": _dist(np.concatenate([r["width_mm"] for r in rows])),
        },
        "task_done": {
            "both": len(both),
            "ours_only": sum(1 for r in rows if r["done"][0] and not r["done"][1]),
            "calvin_only": sum(1 for r in rows if r["done"][1] and not r["done"][0]),
            "neither": sum(1 for r in rows if not r["done"][0] and not r["done"][1]),
            "step_difference_calvin_minus_ours": _dist([c - o for o, c in both]) if both else None,
        },
        "per_task_done": {},
    }
    for r in rows:
        d = out["per_task_done"].setdefault(r["task"], {"episodes": 0, "ours": 0, "calvin": 0})
        d["episodes"] += 1
        d["ours"] += int(bool(r["done"][0]))
        d["calvin"] += int(bool(r["done"][1]))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--starts", type=int, default=100, help="CALVIN evaluation starts (chains' first tasks)")
    p.add_argument("--out", default=None, help="write the summary here (JSON)")
    args = p.parse_args()
    summary = run(args.starts)
    text = json.dumps(summary, indent=1)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
