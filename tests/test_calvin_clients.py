"""CALVIN's own evaluation code as the client of our env, by configuration alone.

CALVIN's ``evaluate_policy`` (its rollout loop, its ``Tasks`` oracle built from its task config, its
``get_sequences`` chains and start states) runs unchanged against ``nlgoals_rs.calvin.CalvinEnv``.
The env is built by CALVIN's ``make_env`` → ``get_env`` from the ``.hydra/merged_config.yaml`` our
exporter writes. CALVIN's code is fetched at a pinned commit (``tests/pinned_code.py``); without the
network these tests are skipped, and the reason says so."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from pinned_code import import_calvin

from nlgoals.data.calvin_export import merged_config_yaml


@pytest.fixture(scope="module")
def calvin():
    return import_calvin()


def calvin_dataset(root: Path, cameras: list[str]) -> Path:
    """A dataset directory as far as CALVIN's ``make_env`` reads it: ``validation/.hydra/merged_config.yaml``."""
    hydra = root / "validation" / ".hydra"
    hydra.mkdir(parents=True)
    (hydra / "merged_config.yaml").write_text(merged_config_yaml("calvin_scene_D", cameras))
    return root


def scripted_model(calvin, env):
    """A ``CalvinBaseModel`` that plays our scripted expert for the task its instruction names
    (looked up in CALVIN's validation annotations)."""
    from calvin_agent.models.calvin_base_model import CalvinBaseModel
    from omegaconf import OmegaConf

    conf = Path(calvin.__file__).parents[2] / "conf" / "annotations" / "new_playtable_validation.yaml"
    task_of = {sentences[0]: task for task, sentences in OmegaConf.load(conf).items()}

    class Scripted(CalvinBaseModel):
        def __init__(self) -> None:
            self.fresh = True

        def reset(self) -> None:
            self.fresh = True

        def step(self, obs, goal):
            try:
                action = env.env.expert_action(task_of[goal], replan=self.fresh)
            except ValueError:  # the expert cannot start this task from here
                action = None
            self.fresh = False
            if action is None:  # plan done or impossible: hold still
                action = np.zeros(7)
                action[6] = env.gripper_action
            action = np.array(action, dtype=np.float64)
            action[6] = 1.0 if action[6] > 0 else -1.0
            return action

    return Scripted()


def run_evaluation(calvin, tmp_path, monkeypatch, chains: int) -> list[int]:
    """CALVIN's ``evaluate_policy`` over its first ``chains`` chains with the scripted model."""
    from nlgoals_rs.calvin import CalvinEnv

    env = calvin.make_env(calvin_dataset(tmp_path / "dataset", []))
    assert isinstance(env, CalvinEnv)
    monkeypatch.setattr(calvin, "NUM_SEQUENCES", chains)
    results = calvin.evaluate_policy(scripted_model(calvin, env), env, epoch=0, eval_log_dir=tmp_path / "log")
    assert len(results) == chains
    return results


def test_calvins_evaluate_policy_runs_on_our_env_with_its_own_oracle(calvin, tmp_path, monkeypatch):
    results = run_evaluation(calvin, tmp_path, monkeypatch, 8)
    # CALVIN's Tasks oracle judged every subtask on our info layout: the expert solves first tasks.
    assert sum(r >= 1 for r in results) >= 7, results


@pytest.mark.slow
def test_the_scripted_model_solves_at_least_95_percent_of_calvins_1000_first_tasks(calvin, tmp_path, monkeypatch):
    results = run_evaluation(calvin, tmp_path, monkeypatch, 1000)
    counts = Counter(results)
    in_a_row = [sum(v for k, v in counts.items() if k >= i) / len(results) for i in range(1, 6)]
    print("CALVIN evaluate_policy, scripted model: in a row", in_a_row, "average length", np.mean(results))
    assert in_a_row[0] >= 0.95
