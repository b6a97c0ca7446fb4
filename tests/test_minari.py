"""BabyAI datasets as Minari datasets (``nlgoals export-minari``): ``minari.load_dataset`` reads them
back episode for episode equal to our reader, Minari's own checks accept them, and the env they
recover is our Gymnasium id with the dataset's confound."""

from __future__ import annotations

import json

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

    from nlgoals.data.minari_format import export_minari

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
    from nlgoals.data.minari_format import METADATA_FIELDS, dataset_id, episode_fields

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
            fields = episode_fields(meta)
            assert set(fields) == set(METADATA_FIELDS)
            for f in METADATA_FIELDS:
                assert fields[f] == pytest.approx(ep[f]) if isinstance(ep[f], float) else fields[f] == ep[f], f
            seen += 1
    assert seen == len(ours)


def test_the_recovered_env_is_ours_with_the_confound_and_replays_an_episode(babyai_small, exported):
    from nlgoals.data.minari_format import dataset_id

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


def test_a_rerun_resumes_and_another_source_under_the_same_name_is_refused(babyai_small, exported):
    from minari.dataset.minari_storage import MinariStorage

    from nlgoals.data.minari_format import MinariFormatError, dataset_id, export_minari

    level = "Custom-GoToColorR-v0"
    data = minari.load_dataset(dataset_id(level, "babyai-small"))
    before = [e.actions.tolist() for e in data.iterate_episodes()]
    # An interrupted run leaves a level unfinished: the next run writes that level again.
    data.storage.update_metadata({"nlgoals_complete": False})
    assert export_minari(babyai_small, "babyai-small", split=None, workers=1, progress=False) == exported
    again = minari.load_dataset(dataset_id(level, "babyai-small"))
    assert MinariStorage.read_raw_metadata(again.storage.data_path)["nlgoals_complete"] is True
    assert [e.actions.tolist() for e in again.iterate_episodes()] == before
    with pytest.raises(MinariFormatError, match="exists already, from another dataset or split"):
        export_minari(babyai_small, "babyai-small", split="train", progress=False)


def test_import_rebuilds_the_dataset_episode_for_episode(babyai_small, exported, tmp_path):
    """export-minari (both splits, every level) -> import-minari loses nothing: the rebuilt shards
    hold the same episodes in the same places, and the same manifest figures."""
    from nlgoals.cli import main
    from nlgoals.data.minari_format import import_minari

    out = tmp_path / "rebuilt"
    report = import_minari("babyai-small", out, progress=False)
    assert report["complete"]
    a, b = nlgoals_rs.Dataset(babyai_small), nlgoals_rs.Dataset(out)
    assert len(a) == len(b) and a.tasks == b.tasks
    for i in range(len(a)):
        ea, eb = a[i], b[i]
        assert ea.keys() == eb.keys()
        for key, value in ea.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(eb[key], value, err_msg=f"episode {i} {key}")
            else:
                assert eb[key] == value, (i, key)
    ma, mb = a.manifest, b.manifest
    assert ma["config"] == mb["config"] and ma["splits"] == mb["splits"]
    for f in sorted(babyai_small.glob("*.mcap")):  # the same build wrote both: the same bytes
        assert (out / f.name).read_bytes() == f.read_bytes(), f.name
    # Another name, or a name whose datasets miss a split, are refused with what to do.
    assert main(["import-minari", "no-such-name", str(tmp_path / "x"), "--no-progress"]) == 2
    with pytest.raises(ValueError, match="no Minari datasets nlgoals/<level>/no-such-name-v0"):
        import_minari("no-such-name", tmp_path / "y", progress=False)


def test_a_train_only_export_names_the_missing_split_on_import(babyai_small, tmp_path, monkeypatch):
    from nlgoals.data.minari_format import export_minari, import_minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    export_minari(babyai_small, "train-only", split="train", progress=False)
    with pytest.raises(ValueError, match=r"export both splits \(export-minari --split both\)"):
        import_minari("train-only", tmp_path / "out", progress=False)


def test_bad_episodes_given_to_the_import_are_errors_naming_the_episode_and_field(babyai_small, tmp_path):
    ds = nlgoals_rs.Dataset(babyai_small)
    config = json.dumps(ds.manifest["config"])
    good = [ds[i] for i in range(len(ds))]
    cases = [
        (lambda e: e.pop("mission"), r"episodes\[3\]: no field \"mission\""),
        (lambda e: e.update(grids=e["grids"].astype(np.int64)), r"episodes\[3\]: grids: expected a uint8 array"),
        (lambda e: e.update(agent_dir=e["agent_dir"][:-1]), r"episodes\[3\]: states disagree"),
        (lambda e: e.update(actions=e["actions"][:-1]), r"episodes\[3\]: "),
        (lambda e: e.update(seed="seven"), r"episodes\[3\]: seed: expected an int"),
    ]
    for k, (edit, message) in enumerate(cases):
        eps = [dict(e) for e in good]
        edit(eps[3])
        with pytest.raises(ValueError, match=message):
            nlgoals_rs.import_babyai_dataset(config, tmp_path / f"out{k}", eps)
    with pytest.raises(ValueError, match="config"):
        nlgoals_rs.import_babyai_dataset("{}", tmp_path / "bad-config", good)
