"""BabyAI datasets as Minari datasets (``nlgoals export-minari``): ``minari.load_dataset`` reads them
back episode for episode equal to our reader, Minari's own checks accept them, and the env they
recover is our Gymnasium id with the dataset's confound."""

from __future__ import annotations

import numpy as np
import pytest

import nlgoals_rs

minari = pytest.importorskip("minari")


@pytest.fixture(scope="module")
def babyai_small(tmp_path_factory):
    out = tmp_path_factory.mktemp("minari") / "babyai-small"
    flags = ["--preset", "babyai-small", "--episodes", "60", "--val-episodes", "12", "--out", str(out), "--quiet"]
    nlgoals_rs.gen_dataset_main(flags)
    return out


@pytest.fixture(scope="module")
def exported(babyai_small, tmp_path_factory):
    import os

    from nlgoals.data.minari_export import export_minari

    root = tmp_path_factory.mktemp("minari-datasets")
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield export_minari(babyai_small, "babyai-small", split=None, progress=False)
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def egocentric(ep: dict, t: int) -> np.ndarray:
    """Minigrid's observation image of state ``t``, built from the stored state alone."""
    carrying = ep["carrying"][t]
    env = nlgoals_rs.GridEnv.from_encoding(
        np.ascontiguousarray(ep["grids"][t]),
        tuple(int(x) for x in ep["agent_pos"][t]),
        int(ep["agent_dir"][t]),
        carrying=None if carrying[0] <= 1 else tuple(int(x) for x in carrying),
    )
    return env.observation()["image"]


def test_each_level_reads_back_episode_for_episode_equal_to_our_reader(babyai_small, exported):
    from nlgoals.data.minari_export import METADATA_FIELDS, dataset_id

    ours = nlgoals_rs.Dataset(babyai_small)
    assert sorted(exported) == sorted(dataset_id(level, "babyai-small") for level in ours.tasks)
    seen = 0
    for level in ours.tasks:
        mine = ours.filter(levels=[level])
        data = minari.load_dataset(dataset_id(level, "babyai-small"))
        assert data.total_episodes == len(mine)
        metadata = list(data.storage.get_episode_metadata(range(len(mine))))
        for k, episode in enumerate(data.iterate_episodes()):
            ep = mine[k]
            n = len(ep["actions"])
            assert len(episode) == n
            np.testing.assert_array_equal(episode.actions, ep["actions"])
            np.testing.assert_array_equal(episode.rewards, ep["rewards"])
            assert episode.terminations[-1] and not episode.terminations[:-1].any()  # success ends it
            assert not episode.truncations.any()
            np.testing.assert_array_equal(episode.observations["direction"], ep["agent_dir"])
            assert episode.observations["mission"] == [ep["mission"]] * (n + 1)
            for t in (0, n // 2, n):  # the replayed views equal views built from the stored states
                np.testing.assert_array_equal(episode.observations["image"][t], egocentric(ep, t))
            np.testing.assert_array_equal(episode.infos["grid"], ep["grids"])
            np.testing.assert_array_equal(episode.infos["agent_pos"], ep["agent_pos"])
            np.testing.assert_array_equal(episode.infos["carrying"], ep["carrying"])
            meta = metadata[k]
            assert int(meta["seed"]) == int(ep["seed"])
            for f in METADATA_FIELDS:
                want = -1 if ep[f] is None else ep[f]
                assert meta[f"nlgoals_{f}"] == want, f
            seen += 1
    assert seen == len(ours)


def test_the_recovered_env_is_ours_with_the_confound_and_replays_an_episode(babyai_small, exported):
    from nlgoals.data.minari_export import dataset_id

    level = "Custom-GoToObjK-v0"
    data = minari.load_dataset(dataset_id(level, "babyai-small"))
    env = data.recover_environment()
    assert env.spec.id == f"nlgoals/{level}" and env.spec.kwargs["confound"] == [["key", "red"]]
    episode = data[0]
    seed = int(next(iter(data.storage.get_episode_metadata([0])))["seed"])
    obs, _ = env.reset(seed=seed)
    np.testing.assert_array_equal(obs["image"], episode.observations["image"][0])
    for t, a in enumerate(episode.actions, start=1):
        obs, reward, terminated, _, _ = env.step(int(a))
        np.testing.assert_array_equal(obs["image"], episode.observations["image"][t])
    assert terminated and reward == pytest.approx(episode.rewards[-1])


def test_minaris_own_checks_accept_the_datasets(exported):
    import gymnasium
    from pinned_code import import_minari_checks

    checks = import_minari_checks()
    for dataset_id in exported:
        data = minari.load_dataset(dataset_id)
        checks.check_data_integrity(data, list(range(data.total_episodes)))
        env = gymnasium.make(data.env_spec)
        checks.check_env_recovery(env, data)


def test_an_existing_dataset_is_refused_not_overwritten(babyai_small, exported):
    from nlgoals.data.minari_export import MinariExportError, export_minari

    with pytest.raises(MinariExportError, match="exist already"):
        export_minari(babyai_small, "babyai-small", progress=False)
