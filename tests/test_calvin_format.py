"""CALVIN's on-disk dataset format, both ways (issue 20 item 4): ``nlgoals export-calvin`` writes
what CALVIN's loaders read (checked with plain numpy, the way ``calvin_agent``'s ``DiskDataset``
loads it), the CALVIN reader reads it back equal to the MCAP reader's values, the reader reads a
directory laid out like CALVIN's ``debug`` dataset and names the file and key of every fault, and
the tabletop pipeline trains and evaluates from a CALVIN directory."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

import nlgoals_rs
from nlgoals.data.calvin import CalvinDataset, CalvinFormatError, is_calvin_dir
from nlgoals.data.tabletop import ProprioNormaliser, load_play, open_dataset

pytestmark = pytest.mark.xdist_group("calvin-format")

CAMERAS = ("rgb_static", "depth_static", "rgb_gripper", "depth_gripper")
SHAPES = {
    "rgb_static": (200, 200, 3),
    "depth_static": (200, 200),
    "rgb_gripper": (84, 84, 3),
    "depth_gripper": (84, 84),
}

#: Switch on once the stored ``rel_actions`` follow CALVIN's definition (computed from ``actions``
#: and ``robot_obs``; issue 20's change to ``crates/rollout``). Until then the check below is skipped.
REL_ACTIONS_FOLLOW_CALVIN = True


def calvin_rel_actions(actions: np.ndarray, robot_obs: np.ndarray) -> np.ndarray:
    """CALVIN's ``rel_actions`` (calvin_env's ``to_relative_action``), written here from its
    definition: the position change clipped to ±0.02 m and the wrapped Euler change to ±0.05 rad,
    each scaled to [-1, 1], then the gripper command."""
    pos = np.clip(actions[..., :3] - robot_obs[..., :3], -0.02, 0.02) / 0.02
    turn = (actions[..., 3:6] - robot_obs[..., 3:6] + np.pi) % (2 * np.pi) - np.pi
    return np.concatenate([pos, np.clip(turn, -0.05, 0.05) / 0.05, actions[..., 6:]], axis=-1)


def assert_rel_actions_follow_calvin(split_dir: Path) -> None:
    """Every written frame's ``rel_actions`` is CALVIN's formula of its ``actions`` and ``robot_obs``."""
    for s, e in np.load(split_dir / "ep_start_end_ids.npy"):
        for t in range(s, e + 1):
            with np.load(split_dir / f"episode_{t:07d}.npz") as z:
                np.testing.assert_allclose(
                    z["rel_actions"], calvin_rel_actions(z["actions"], z["robot_obs"]), rtol=0, atol=1e-12
                )


@pytest.fixture(scope="module")
def play(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("calvin") / "play"
    flags = ["--preset", "tabletop-play", "--episodes", "3", "--val-episodes", "1", "--steps", "400"]
    nlgoals_rs.gen_dataset_main([*flags, "--cameras", ",".join(CAMERAS), "--out", str(out), "--quiet"])
    return out


#: A stand-in for CALVIN's validation annotations file: a sentence per task, in its format.
VALIDATION_SENTENCE = "calvin's sentence for {}"


@pytest.fixture(scope="module")
def exported(play) -> Path:
    from nlgoals.cli import main

    out = play.parent / "calvin"
    annotations = play.parent / "new_playtable_validation.yaml"
    annotations.write_text("".join(f'{t}: ["{VALIDATION_SENTENCE.format(t)}"]\n' for t in nlgoals_rs.tabletop_tasks()))
    flags = ["--embeddings", "none", "--calvin-annotations", str(annotations), "--no-progress"]
    assert main(["export-calvin", str(play), str(out), *flags]) == 0
    return out


# -- (a) the round trip ---------------------------------------------------------------------------


def test_the_export_reads_back_equal_to_the_mcap_reader(play, exported):
    src = nlgoals_rs.TabletopDataset(play)
    ds = CalvinDataset(exported, "play")
    assert len(ds) == len(src) == 4 and ds.cameras == list(CAMERAS)
    np.testing.assert_array_equal(ds.info()["split"], src.info()["split"])
    np.testing.assert_array_equal(ds.info()["length"], src.info()["length"])
    windows = 0
    for i in range(len(src)):
        a, b = src[i], ds[i]
        for key in ("robot_obs", "scene_obs", "actions", "rel_actions"):
            assert b[key].dtype == np.float64
            np.testing.assert_array_equal(b[key], a[key], err_msg=f"episode {i} {key}")
        for camera in CAMERAS:
            np.testing.assert_array_equal(ds.frames(i, camera), src.frames(i, camera), err_msg=f"episode {i} {camera}")
        assert [(w["start"], w["end"], w["task"], w["instruction"]) for w in b["windows"]] == [
            (w["start"], w["end"], w["task"], w["instruction"]) for w in a["windows"]
        ]
        windows += len(a["windows"])
    assert windows > 0
    # The language view: one episode per window, its frames the play frames it spans.
    lang = CalvinDataset(exported, "lang")
    assert len(lang) == windows
    first = 0
    for i in range(len(src)):
        for w in src[i]["windows"]:
            ep = lang[first]
            assert ep["instruction"] == w["instruction"] and lang.tasks[ep["task"]] == w["task"]
            assert ep["length"] == w["end"] - w["start"]
            np.testing.assert_array_equal(ep["robot_obs"], src[i]["robot_obs"][w["start"] : w["end"] + 1])
            last = lang.frames(first, "rgb_static", ep["length"], ep["length"] + 1)
            np.testing.assert_array_equal(last, src.frames(i, "rgb_static", w["end"], w["end"] + 1))
            first += 1
    # What the tabletop loaders see is the same from either directory.
    norm = ProprioNormaliser.from_dataset(play)
    np.testing.assert_allclose(ProprioNormaliser.from_dataset(exported).mean, norm.mean, rtol=1e-12, atol=1e-12)
    for split in ("train", "val"):
        x = load_play(play, split, (32,), norm, exported.parent / "cache-mcap", progress=False)
        y = load_play(exported, split, (32,), norm, exported.parent / "cache-calvin", progress=False)
        for field in ("proprio", "actions", "starts", "lengths"):
            np.testing.assert_array_equal(getattr(y, field), getattr(x, field), err_msg=field)
        np.testing.assert_array_equal(y.frames[32], x.frames[32])
        lazy = load_play(
            exported, split, (32,), norm, exported.parent / "cache-calvin", in_memory=False, progress=False
        )
        rows = np.arange(5)[None] + x.starts[-1]
        np.testing.assert_array_equal(lazy.frames[32][rows], x.frames[32][rows])


def test_the_written_files_load_the_way_calvins_loaders_load_them(play, exported):
    src = nlgoals_rs.TabletopDataset(play)
    manifest = src.manifest
    info = src.info()
    record = json.loads((exported / "export.json").read_text())
    assert record["complete"] and record["embeddings"] == {"kind": "none", "model": None, "dim": 384}
    seen: set[int] = set()
    next_frame = 0
    for split, name in (("train", "training"), ("val", "validation")):
        d = exported / name
        ids = np.load(d / "ep_start_end_ids.npy")
        lens = np.load(d / "ep_lens.npy")
        n_eps = int((info["split"] == (split == "val")).sum())
        assert ids.shape == (n_eps, 2) and np.issubdtype(ids.dtype, np.integer)
        np.testing.assert_array_equal(lens, ids[:, 1] - ids[:, 0] + 1)
        # CALVIN's naming lookup: the first .npz os.scandir meets sets the prefix and the digits.
        first_npz = next(e.name for e in os.scandir(d) if e.name.endswith(".npz"))
        assert first_npz.startswith("episode_") and len(first_npz) == len("episode_0000000.npz")
        scene = np.load(d / "scene_info.npy", allow_pickle=True).item()
        assert scene == {"calvin_scene_D": [int(ids[0, 0]), int(ids[-1, 1])]}
        for s, e in ids.tolist():
            assert s == next_frame  # consecutive global indices, training first
            next_frame = e + 1
            for t in range(s, e + 1):
                assert t not in seen
                seen.add(t)
                z = np.load(d / f"episode_{t:07d}.npz")  # as DiskDataset's load_npz
                assert set(z.files) == {"actions", "rel_actions", "robot_obs", "scene_obs", *CAMERAS}
                for cam in CAMERAS:
                    assert z[cam].shape == SHAPES[cam]
                    assert z[cam].dtype == (np.uint8 if cam.startswith("rgb") else np.float32)
                assert z["actions"].shape == z["rel_actions"].shape == (7,)
                assert z["robot_obs"].shape == (15,) and z["scene_obs"].shape == (24,)
                if t < e:  # the absolute action is the next frame's TCP pose
                    with np.load(d / f"episode_{t + 1:07d}.npz") as nxt:
                        np.testing.assert_array_equal(z["actions"][:6], nxt["robot_obs"][:6])
                else:  # the last state holds still
                    np.testing.assert_array_equal(z["actions"][:6], z["robot_obs"][:6])
                    np.testing.assert_array_equal(z["rel_actions"], [0, 0, 0, 0, 0, 0, z["robot_obs"][14]])
        lang = np.load(d / "lang_annotations" / "auto_lang_ann.npy", allow_pickle=True).item()
        indx, emb = lang["info"]["indx"], lang["language"]["emb"]
        assert len(lang["language"]["ann"]) == len(lang["language"]["task"]) == len(indx) == emb.shape[0]
        assert emb.shape[1:] == (1, 384) and emb.dtype == np.float32 and not emb.any()
        assert set(lang["language"]["task"]) <= set(nlgoals_rs.tabletop_tasks())
        for start, end in indx:  # inclusive ends, inside one episode
            assert any(s <= start <= end <= e for s, e in ids.tolist()), (start, end)
        stats = yaml.safe_load((d / "statistics.yaml").read_text())
        for key, n in (("robot_obs", 15), ("scene_obs", 24)):
            (norm,) = stats[key]
            assert norm["_target_"] == "calvin_agent.utils.transforms.NormalizeVector"
            assert len(norm["mean"]) == len(norm["std"]) == n
            ours = manifest["statistics"][key]
            np.testing.assert_allclose(norm["mean"], ours["mean"], rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(norm["std"], ours["std"], rtol=1e-6, atol=1e-9)
        assert len(stats["act_min_bound"]) == len(stats["act_max_bound"]) == 7
        assert np.all(np.array(stats["act_min_bound"]) <= np.array(stats["act_max_bound"]))
    assert next_frame == int((info["length"] + 1).sum())
    # Validation's embeddings.npy, as CALVIN's models load it: {ann[0]: emb} over every task.
    table = np.load(exported / "validation" / "lang_annotations" / "embeddings.npy", allow_pickle=True).item()
    assert set(table) == set(nlgoals_rs.tabletop_tasks())
    # CALVIN's evaluation looks each task up by its validation sentence; ours comes second.
    by_text = {v["ann"][0]: v["emb"] for v in table.values()}
    assert by_text[VALIDATION_SENTENCE.format("open_drawer")].shape == (2, 1, 384)
    assert table["open_drawer"]["ann"][1] == nlgoals_rs.tabletop_instructions("open_drawer")[1]
    assert not (exported / "training" / "lang_annotations" / "embeddings.npy").exists()


def test_each_split_carries_a_merged_config_that_builds_our_env_through_hydra(exported):
    """What CALVIN's ``get_env(split_dir)`` does with ``.hydra/merged_config.yaml``: load it with
    OmegaConf and instantiate ``env`` with hydra (the same calls, made here without CALVIN's code)."""
    hydra = pytest.importorskip("hydra")
    from omegaconf import OmegaConf

    from nlgoals_rs.calvin import CalvinEnv

    for split in ("training", "validation"):
        conf = OmegaConf.load(exported / split / ".hydra" / "merged_config.yaml")
        assert set(conf.cameras) == {"static", "gripper"}
        env = hydra.utils.instantiate(conf.env, show_gui=False, use_vr=False, use_scene_info=True)
        assert isinstance(env, CalvinEnv) and env.scene == "calvin_scene_D"
        obs = env.reset()
        assert set(obs["rgb_obs"]) == {"rgb_static", "rgb_gripper"}
        assert env.get_info()["scene_info"]["fixed_objects"]["table"]["uid"] == 5
    # CALVIN's wrapper drops the cameras its model does not read before building the env.
    del conf.cameras["gripper"]
    env = hydra.utils.instantiate(conf.env, show_gui=False, use_vr=False, use_scene_info=True)
    assert set(env.reset()["rgb_obs"]) == {"rgb_static"}


def test_calvin_annotations_that_miss_a_task_are_refused(play, tmp_path):
    from nlgoals.data.calvin_export import embedder_from_arg, export_calvin

    bad = tmp_path / "val.yaml"
    bad.write_text('open_drawer: ["pull it"]\n')
    with pytest.raises(ValueError, match=r"val\.yaml: no instruction for rotate_red_block_right"):
        export_calvin(play, tmp_path / "out", embeddings=embedder_from_arg("none"), calvin_annotations=bad)


def test_written_rel_actions_follow_calvins_formula_once_the_stored_ones_do(play, exported):
    src = nlgoals_rs.TabletopDataset(play)
    ep = src[0]
    follows = np.allclose(ep["rel_actions"], calvin_rel_actions(ep["actions"], ep["robot_obs"][:-1]), atol=1e-12)
    if not REL_ACTIONS_FOLLOW_CALVIN:
        pytest.skip(f"switched off (REL_ACTIONS_FOLLOW_CALVIN); the stored rel_actions follow CALVIN's now: {follows}")
    assert follows
    for name in ("training", "validation"):
        assert_rel_actions_follow_calvin(exported / name)


def test_an_interrupted_export_resumes_and_other_settings_are_refused(play, tmp_path):
    from nlgoals.cli import main
    from nlgoals.data.calvin_export import embedder_from_arg, export_calvin

    out = tmp_path / "calvin"
    none = embedder_from_arg("none")
    export_calvin(play, out, embeddings=none, splits=("val",), first_frame=358482, progress=False)
    d = out / "validation"
    files = sorted(d.glob("episode_*.npz"))
    assert files[0].name == f"episode_{358482 + 1203:07d}.npz"  # after the 3 x 401 training frames
    before = {f.name: f.read_bytes() for f in files}
    for f in files[3:7]:
        f.unlink()
    (d / "ep_start_end_ids.npy").unlink()
    (d / ".episode_9999999.npz.123.part").write_bytes(b"torn")
    record = export_calvin(play, out, embeddings=none, splits=("val",), first_frame=358482, progress=False)
    assert record["frames_written"] == 4 and record["frames_kept"] == len(files) - 4
    assert {f.name: f.read_bytes() for f in sorted(d.glob("episode_*.npz"))} == before
    assert not list(d.glob(".*.part")) and (d / "ep_start_end_ids.npy").exists()
    with pytest.raises(ValueError, match=r"export\.json: this directory holds an export with first_frame = 358482"):
        export_calvin(play, out, embeddings=none, splits=("val",), first_frame=0, progress=False)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"other: exists and is not an export-calvin directory"):
        export_calvin(play, tmp_path / "other", embeddings=none, progress=False)
    assert main(["export-calvin", str(play), str(tmp_path / "x"), "--no-progress"]) == 2
    with pytest.raises(ValueError, match="expected one of none, minilm, backbone:FILE"):
        embedder_from_arg("word2vec")
    try:
        import sentence_transformers  # noqa: F401

        message = r"nowhere is not a local model directory"
    except ImportError:
        message = r"needs the sentence-transformers package, which is not installed"
    with pytest.raises(ValueError, match=message):
        embedder_from_arg(f"sentence-transformers:{tmp_path / 'nowhere'}")


def test_a_language_dataset_exports_each_window_whole_and_reads_back_as_its_windows(tmp_path):
    from nlgoals.data.calvin_export import embedder_from_arg, export_calvin
    from nlgoals.data.tabletop import goal_pairs
    from nlgoals.eval.tabletop import start_windows

    src_path, out = tmp_path / "lang", tmp_path / "calvin"
    flags = [
        "--preset",
        "tabletop-lang",
        "--episodes",
        "2",
        "--val-episodes",
        "1",
        "--levels",
        "turn_on_led,open_drawer",
    ]
    nlgoals_rs.gen_dataset_main([*flags, "--cameras", "rgb_static", "--out", str(src_path), "--quiet"])
    export_calvin(src_path, out, embeddings=embedder_from_arg("none"), progress=False)
    src, lang = nlgoals_rs.TabletopDataset(src_path), open_dataset(out, "lang")
    assert len(lang) == len(src) == 3 and lang.cameras == ["rgb_static"]
    np.testing.assert_array_equal(lang.info()["split"], src.info()["split"])
    for i in range(len(src)):
        a, b = src[i], lang[i]
        assert (lang.tasks[b["task"]], b["instruction"], b["length"]) == (
            src.tasks[a["task"]],
            a["instruction"],
            a["length"],
        )
        for key in ("robot_obs", "scene_obs", "actions", "rel_actions"):
            np.testing.assert_array_equal(b[key], a[key])
        np.testing.assert_array_equal(lang.frames(i), src.frames(i))
    for split in ("train", "val"):
        frames, texts = goal_pairs(out, split, 32)
        expected_frames, expected_texts = goal_pairs(src_path, split, 32)
        assert texts == expected_texts
        np.testing.assert_array_equal(frames, expected_frames)
    assert start_windows(lang, ["turn_on_led", "open_drawer"], 2, "val") == start_windows(
        src, ["turn_on_led", "open_drawer"], 2, "val"
    )


# -- (b) a directory laid out like CALVIN's debug dataset -------------------------------------------


def _image(rng: np.random.Generator, shape, dtype) -> np.ndarray:
    """A frame of one value per frame with a random patch (distinct frames that compress fast)."""
    a = np.full(shape, rng.integers(0, 200), dtype) if dtype == np.uint8 else np.full(shape, rng.random(), dtype)
    a[:4, :4] = rng.integers(0, 256, a[:4, :4].shape) if dtype == np.uint8 else rng.random(a[:4, :4].shape)
    return a


def _frame(rng: np.random.Generator, t: int) -> dict:
    robot = rng.normal(size=15)
    robot[14] = 1.0
    return {
        "actions": rng.normal(size=7),
        "rel_actions": np.clip(rng.normal(size=7), -1, 1),
        "robot_obs": robot,
        "scene_obs": rng.normal(size=24) + t,
        "rgb_static": _image(rng, (200, 200, 3), np.uint8),
        "rgb_gripper": _image(rng, (84, 84, 3), np.uint8),
        "rgb_tactile": _image(rng, (160, 120, 6), np.uint8),
        "depth_static": _image(rng, (200, 200), np.float32),
        "depth_gripper": _image(rng, (84, 84), np.float32),
        "depth_tactile": _image(rng, (160, 120, 2), np.float32),
    }


CALVIN_STATISTICS = """\
robot_obs:
  - _target_: calvin_models.calvin_agent.utils.transforms.NormalizeVector
    mean: [0.039233, -0.118554, 0.507826, 1.079174, -0.083069, 1.579753, 0.054622, -0.736859, 1.017769,
           1.792879, -2.099604, -0.993738, 1.790842, 0.586534, 0.095367]
    std: [0.150769, 0.1104, 0.06253, 2.883517, 0.126405, 0.377196, 0.030152, 0.334392, 0.172714, 0.240513,
          0.3842, 0.198596, 0.158712, 0.346865, 0.995442]
scene_obs:
  - _target_: calvin_models.calvin_agent.utils.transforms.NormalizeVector
    mean: [0.150934, 0.119917, 0.000239, 0.042049, 0.487755, 0.47448, 0.057482, -0.088074, 0.431237, 0.046034,
           0.030599, 0.027333, -0.05044, -0.042021, 0.456659, -0.001584, -0.003418, 0.131416, 0.087418, -0.078493,
           0.46064, 0.001148, -0.001279, 0.205432]
    std: [0.125389, 0.09837, 0.000202, 0.042218, 0.499864, 0.499386, 0.164567, 0.075981, 0.020565, 0.105433,
          0.08453, 1.825066, 0.147462, 0.075213, 0.029175, 0.137714, 0.07968, 1.759812, 0.143108, 0.101418,
          0.030716, 0.099021, 0.068698, 1.766279]
act_max_bound: [0.42, 0.11, 0.79, 3.14, 0.62, 3.14, 1.0]
act_min_bound: [-0.43, -0.54, 0.29, -3.14, -0.81, -3.14, -1.0]
"""


@pytest.fixture(scope="module")
def debug_built(tmp_path_factory) -> tuple[Path, dict]:
    """A small directory laid out as CALVIN's ``calvin_debug_dataset``: one training episode from
    global frame 358482, a validation split of two episodes further on, tactile keys in every frame,
    ``auto_lang_ann.npy`` with inclusive (start, end) windows (one ending on an episode's last
    frame), ``embeddings.npy`` in validation, ``statistics.yaml`` in CALVIN's style."""
    rng = np.random.default_rng(0)
    root = tmp_path_factory.mktemp("debug") / "calvin_debug_dataset"
    splits = {"training": [(358482, 358521)], "validation": [(553567, 553596), (553597, 553619)]}
    frames = {}
    for name, episodes in splits.items():
        d = root / name
        (d / "lang_annotations").mkdir(parents=True)
        for s, e in episodes:
            for t in range(s, e + 1):
                frames[t] = _frame(rng, t)
                np.savez_compressed(d / f"episode_{t:07d}.npz", **frames[t])
        ids = np.array(episodes)
        np.save(d / "ep_start_end_ids.npy", ids)
        np.save(d / "ep_lens.npy", ids[:, 1] - ids[:, 0] + 1)
        np.save(d / "scene_info.npy", {"calvin_scene_D": [int(ids.min()), int(ids.max())]})
        (d / "statistics.yaml").write_text(CALVIN_STATISTICS)
    windows = {
        "training": [(358490, 358521, "open_drawer", "pull the handle to open the drawer")],
        "validation": [
            (553570, 553590, "turn_on_led", "press the button to turn on the led light"),
            (553600, 553619, "lift_red_block_table", "pick up the red block from the table"),
        ],
    }
    for name, ws in windows.items():
        lang = {
            "language": {
                "ann": [w[3] for w in ws],
                "task": [w[2] for w in ws],
                "emb": rng.normal(size=(len(ws), 1, 384)).astype(np.float32),
            },
            "info": {"episodes": [], "indx": [(w[0], w[1]) for w in ws]},
        }
        np.save(root / name / "lang_annotations" / "auto_lang_ann.npy", lang)
    emb = {"turn_on_led": {"emb": np.ones((1, 1, 384), np.float32), "ann": ["switch on the led"]}}
    np.save(root / "validation" / "lang_annotations" / "embeddings.npy", emb)
    return root, frames


@pytest.fixture
def debug_like(debug_built, tmp_path) -> tuple[Path, dict]:
    """A fresh copy of ``debug_built`` for a test to damage."""
    import shutil

    root, frames = debug_built
    return Path(shutil.copytree(root, tmp_path / root.name)), frames


def test_the_reader_reads_a_directory_laid_out_like_calvins_debug_dataset(debug_like):
    import pickle

    from nlgoals.data.world import world_of

    root, frames = debug_like
    assert is_calvin_dir(root) and is_calvin_dir(root / "validation") and not is_calvin_dir(root.parent)
    assert world_of(root) == "tabletop"
    ds = open_dataset(root, "play")
    assert isinstance(ds, CalvinDataset) and open_dataset(root, "play") is ds  # opened once
    assert len(ds) == 3 and ds.tasks == ["play"] and ds.cameras == list(CAMERAS)
    np.testing.assert_array_equal(ds.info()["split"], [0, 1, 1])
    np.testing.assert_array_equal(ds.info()["length"], [39, 29, 22])
    ep = ds[1]
    assert ep["first_frame"] == 553567 and ep["split"] == "val" and ep["length"] == 29
    for key in ("robot_obs", "scene_obs"):
        np.testing.assert_array_equal(ep[key], [frames[t][key] for t in range(553567, 553597)])
    np.testing.assert_array_equal(ep["actions"], [frames[t]["actions"] for t in range(553567, 553596)])
    np.testing.assert_array_equal(ds.frame("val", 553596)["actions"], frames[553596]["actions"])
    np.testing.assert_array_equal(
        ds.frames(1, "depth_gripper", 2, 4), [frames[t]["depth_gripper"] for t in (553569, 553570)]
    )
    assert ep["windows"] == [
        {"start": 3, "end": 23, "task": "turn_on_led", "instruction": "press the button to turn on the led light"}
    ]
    assert ds.statistics["robot_obs"]["mean"][0] == 0.039233 and len(ds.statistics["scene_obs"]["std"]) == 24
    assert ds.statistics["actions"]["min"][6] == -1.0
    norm = ProprioNormaliser.from_dataset(root)
    assert norm.std[3] == 2.883517
    lang = CalvinDataset(root, "lang")
    assert len(lang) == 3 and lang.tasks[:34] == nlgoals_rs.tabletop_tasks()
    np.testing.assert_array_equal(lang.info()["split"], [0, 1, 1])
    np.testing.assert_array_equal(lang.info()["length"], [31, 20, 19])
    w = lang[2]
    assert lang.tasks[w["task"]] == "lift_red_block_table" and w["instruction"].startswith("pick up the red")
    assert w["emb"].shape == (1, 384)
    np.testing.assert_array_equal(w["scene_obs"][0], frames[553600]["scene_obs"])
    np.testing.assert_array_equal(
        lang.frames(2, "rgb_static", 19, 20)[0], frames[553619]["rgb_static"]
    )  # inclusive end
    assert lang.splits["val"].embeddings["turn_on_led"]["ann"] == ["switch on the led"]
    assert len(pickle.loads(pickle.dumps(lang))) == 3
    val = CalvinDataset(root / "validation")  # a split directory on its own
    assert list(val.splits) == ["val"] and len(val) == 2
    with pytest.raises(IndexError, match=r"frames 0\.\.50 out of range"):
        ds.frames(0, "rgb_static", 0, 50)
    with pytest.raises(IndexError, match="episode 3 out of range"):
        ds[3]


def _resave(path: Path, **changes) -> None:
    with np.load(path) as z:
        arrays = dict(z)
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez_compressed(path, **arrays)


def _relang(path: Path, change) -> None:
    lang = np.load(path, allow_pickle=True).item()
    change(lang)
    np.save(path, lang)


def _share_frames(root: Path) -> None:
    """Validation's first episode made of training's frames 358500..358510 (copied there)."""
    import shutil

    for t in range(358500, 358511):
        shutil.copy(root / "training" / f"episode_{t:07d}.npz", root / "validation")
    np.save(root / "validation" / "ep_start_end_ids.npy", np.array([(358500, 358510), (553597, 553619)]))
    np.save(root / "validation" / "ep_lens.npy", np.array([11, 23]))
    _relang(root / "validation" / "lang_annotations" / "auto_lang_ann.npy", lambda d: d["info"]["indx"].pop(0))
    _relang(root / "validation" / "lang_annotations" / "auto_lang_ann.npy", lambda d: d["language"]["ann"].pop(0))
    _relang(root / "validation" / "lang_annotations" / "auto_lang_ann.npy", lambda d: d["language"]["task"].pop(0))
    _relang(
        root / "validation" / "lang_annotations" / "auto_lang_ann.npy",
        lambda d: d["language"].__setitem__("emb", d["language"]["emb"][1:]),
    )


FAULTS = {
    "missing key": (
        lambda r: _resave(r / "training" / "episode_0358490.npz", robot_obs=None),
        lambda ds: ds[0]["robot_obs"],
        r"training/episode_0358490\.npz: no key 'robot_obs'",
    ),
    "wrong shape": (
        lambda r: _resave(r / "validation" / "episode_0553570.npz", rgb_static=np.zeros((100, 100, 3), np.uint8)),
        lambda ds: ds.frames(1, "rgb_static"),
        r"validation/episode_0553570\.npz: rgb_static has shape \(100, 100, 3\) uint8, expected \(200, 200, 3\)",
    ),
    "wrong vector length": (
        lambda r: _resave(r / "training" / "episode_0358482.npz", scene_obs=np.zeros(23)),
        lambda ds: ds[0]["scene_obs"],
        r"episode_0358482\.npz: scene_obs has shape \(23,\)",
    ),
    "gap in an episode": (
        lambda r: (r / "training" / "episode_0358500.npz").unlink(),
        None,
        r"training/episode_0358500\.npz: missing, a gap in the frame numbering of episode 0 \(358482\.\.358521",
    ),
    "window outside every episode": (
        lambda r: _relang(
            r / "validation" / "lang_annotations" / "auto_lang_ann.npy",
            lambda d: d["info"]["indx"].__setitem__(1, (553590, 553600)),
        ),
        None,
        r"auto_lang_ann\.npy: info\.indx\[1\] = \(553590, 553600\) is outside every episode",
    ),
    "missing language key": (
        lambda r: _relang(
            r / "training" / "lang_annotations" / "auto_lang_ann.npy", lambda d: d["language"].pop("emb")
        ),
        None,
        r"training/lang_annotations/auto_lang_ann\.npy: no key language\.emb",
    ),
    "annotation count mismatch": (
        lambda r: _relang(
            r / "validation" / "lang_annotations" / "auto_lang_ann.npy", lambda d: d["language"]["ann"].pop()
        ),
        None,
        r"language\.ann has 1 entries, language\.task 2, info\.indx 2",
    ),
    "episode lengths disagree": (
        lambda r: np.save(r / "validation" / "ep_lens.npy", np.array([30, 20])),
        None,
        r"validation/ep_lens\.npy: \[30, 20\] does not match",
    ),
    "frames in both splits": (
        lambda r: _share_frames(r),
        None,
        r"frames 358500\.\.358510 are also in .*training/ep_start_end_ids\.npy",
    ),
    "statistics without std": (
        lambda r: (r / "training" / "statistics.yaml").write_text(CALVIN_STATISTICS.replace("    std:", "    sd:", 1)),
        None,
        r"training/statistics\.yaml: no key robot_obs\.std",
    ),
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_bad_calvin_directories_name_the_file_and_key(debug_like, fault):
    root, _ = debug_like
    damage, read, message = FAULTS[fault]
    damage(root)
    with pytest.raises(CalvinFormatError, match=message):
        ds = CalvinDataset(root, "play")
        if read is not None:
            read(ds)


# -- (c) training and evaluation from a CALVIN directory -------------------------------------------


def test_the_tabletop_pipeline_trains_and_evaluates_from_a_calvin_directory(exported, tmp_path):
    import torch

    from nlgoals.backbones import load_backbone_file
    from nlgoals.checkpoint import read_kind
    from nlgoals.cli import main
    from nlgoals.data import cached_features
    from nlgoals.data.calvin_export import embedder_from_arg
    from nlgoals.train.clipt import CLIPTTrainConfig, train_clipt
    from nlgoals.train.tabletop import TabletopGCBCConfig, tabletop_policy_config, train_tabletop_gcbc

    data = str(exported)
    bb, c1 = tmp_path / "backbone.pt", tmp_path / "clipt-1p"
    assert main(["pretrain-backbone", "--data", data, "--out", str(bb), "--epochs", "1", "--emb-dim", "16"]) == 0
    # CLIPT on the directory's language windows (a third of the training windows held out, so
    # its validation loss has the two pairs a contrastive loss needs).
    backbone = load_backbone_file(bb)
    feats = cached_features(backbone, data, tmp_path / "features", frame_size=64, progress=False)
    assert len(feats.ids("train")) >= 6 and len(feats.ids("val")) >= 2
    config = CLIPTTrainConfig(out=str(c1), phase="1p", max_epochs=1, batch_size=4, val_fraction=0.34)
    clipt = train_clipt(config, feats, backbone.reference(), progress=False)
    # GCBC through its entry point, reading the play episodes (and their frames) from the directory.
    gcbc = tmp_path / "gcbc"
    config = TabletopGCBCConfig(
        data=data,
        clipt=str(clipt),
        out=str(gcbc),
        policy=tabletop_policy_config(16),
        frame_size=64,
        window_stride=32,
        epochs=1,
        val_windows=32,
    )
    ckpt = read_kind(train_tabletop_gcbc(config, progress=False), "tabletop policy", ("gcbc-tabletop",))
    assert ckpt["config"]["data"] == data and ckpt["epoch"] == 1 and ckpt["step"] >= 1
    np.testing.assert_allclose(ckpt["proprio_stats"]["mean"], ProprioNormaliser.from_dataset(data).mean)
    # Evaluation starts from the validation windows' first states and their goal frames.
    lang = CalvinDataset(exported, "lang")
    val = np.flatnonzero(lang.info()["split"] == 1)
    task = lang.tasks[lang[int(val[0])]["task"]]
    report = tmp_path / "eval" / "visual.json"
    ev = ["eval", "tabletop", "--policy", str(gcbc / "checkpoint.pt"), "--data", data, "--modality", "visual"]
    assert main([*ev, "--num-rollouts", "2", "--max-steps", "5", "--tasks", task, "--out", str(report)]) == 0
    r = json.loads(report.read_text())
    assert r["per_task"][task]["rollouts"] == 2 and r["per_task"][task]["episodes"][0] == int(val[0])
    # The backbone's text encoder as the export's embedding function.
    embed = embedder_from_arg(f"backbone:{bb}")
    texts = ["open the drawer", "push the button"]
    with torch.no_grad():
        expected = backbone.encode_text(texts).numpy()
    assert embed.dim == 16 and embed.record()["kind"] == "backbone"
    np.testing.assert_array_equal(embed(texts)[:, 0], expected)


# -- (c) CALVIN's pickled files, read as data only ----------------------------------------------------


class _Planted:
    """An object whose unpickling would run a shell command."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_calvins_own_embeddings_with_omegaconf_lists_read_without_omegaconf(tmp_path):
    """CALVIN's writer stores each task's ``ann`` as the OmegaConf ``ListConfig`` of its config
    (with the config behind it, through the parent link); the reader gives plain lists."""
    from omegaconf import OmegaConf

    from nlgoals.data.calvin import read_embeddings

    cfg = OmegaConf.create({"val_instructions": {"open_drawer": ["open it", "pull the handle"]}, "x": {"y": 1.5}})
    table = {t: {"emb": np.ones((len(a), 1, 4), np.float32), "ann": a} for t, a in cfg.val_instructions.items()}
    path = tmp_path / "embeddings.npy"
    np.save(path, table, allow_pickle=True)
    read = read_embeddings(path)
    assert read["open_drawer"]["ann"] == ["open it", "pull the handle"]
    assert type(read["open_drawer"]["ann"]) is list and read["open_drawer"]["emb"].shape == (2, 1, 4)


def test_a_planted_pickle_is_refused_and_runs_nothing(tmp_path):
    from nlgoals.data.calvin import read_embeddings
    from nlgoals.data.npy import UnsafePickleError, load_npy

    marker = tmp_path / "ran"
    planted = tmp_path / "embeddings.npy"
    np.save(planted, {"open_drawer": {"emb": np.zeros((1, 1, 4)), "ann": [_Planted(marker)]}}, allow_pickle=True)
    with pytest.raises(CalvinFormatError, match=r"embeddings\.npy: refusing to unpickle posix\.system"):
        read_embeddings(planted)
    lang = tmp_path / "auto_lang_ann.npy"
    np.save(lang, {"language": {"ann": [_Planted(marker)]}}, allow_pickle=True)
    with pytest.raises(UnsafePickleError, match="auto_lang_ann"):
        load_npy(lang, pickled=True)
    assert not marker.exists()
    with pytest.raises(ValueError, match="pickled objects where an array of numbers"):
        load_npy(lang)


# -- (d) the round trip through CALVIN's own loader ----------------------------------------------------


def test_calvins_data_module_loads_the_export_and_its_windows_are_the_sources_frames(play, exported):
    """export-calvin -> CALVIN's ``CalvinDataModule`` (its hydra config, ``DiskDataset``s of both
    kinds) -> the windows it serves equal the source shards' frames, states and actions (CALVIN's
    code fetched at a pinned commit; skipped without it)."""
    import torch
    from pinned_code import import_calvin_data_module

    calvin_data_module = import_calvin_data_module()
    from nlgoals.data.calvin_export import hold_action
    from nlgoals.data.tabletop import ProprioNormaliser

    dm = calvin_data_module(exported)
    src = nlgoals_rs.TabletopDataset(play)
    info = src.info()
    # Global frame -> (episode, state), as the export numbers them: training episodes, then validation.
    where, g = {}, 0
    for code in (0, 1):
        for i in np.flatnonzero(info["split"] == code).tolist():
            for t in range(int(info["length"][i]) + 1):
                where[g] = (i, t)
                g += 1
    normalise = ProprioNormaliser(**{k: src.manifest["statistics"]["robot_obs"][k] for k in ("mean", "std")})
    checked = 0
    for kind, ds in sorted(dm.val_datasets.items()):
        window = ds.min_window_size  # every start serves at least this many frames
        for idx in (0, len(ds) // 2, len(ds) - 1):
            item = ds[(idx, window)]  # padded to max_window_size by repeating the last frame: compare the window
            start = int(ds.episode_lookup[idx])
            i, t0 = where[start]
            ep = src[i]
            assert all(where[start + k] == (i, t0 + k) for k in range(window)), "a window stays in its episode"
            rows = slice(t0, t0 + window)
            w = slice(0, window)
            np.testing.assert_array_equal(item["state_info"]["robot_obs"][w].numpy(), ep["robot_obs"][rows])
            np.testing.assert_array_equal(item["state_info"]["scene_obs"][w].numpy(), ep["scene_obs"][rows])
            frames = src.frames(i, "rgb_static", t0, t0 + window)
            assert item["rgb_obs"]["rgb_static"].dtype == torch.uint8
            np.testing.assert_array_equal(item["rgb_obs"]["rgb_static"][w].permute(0, 2, 3, 1).numpy(), frames)
            # The episode's last state has no action; the export gives it the hold action.
            actions = np.concatenate([ep["actions"], hold_action(ep["robot_obs"][-1])[0][None]])
            np.testing.assert_allclose(item["actions"][w].numpy(), actions[rows], rtol=0, atol=1e-6)
            np.testing.assert_allclose(item["robot_obs"][w].numpy(), normalise(ep["robot_obs"][rows]), atol=1e-4)
            if kind == "lang":
                assert item["lang"].shape == (384,)
            checked += 1
    assert checked == 6
