"""Tabletop datasets: shards the official ``mcap`` reader decodes with the embedded schemas, camera
frames that are valid Foxglove images equal to the Python env's, episodes that start where
``TabletopEnv.reset(seed)`` starts (or, as play does for half of them, from a layout like CALVIN's
evaluation starts), and manifest statistics equal to the stored episodes'."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import nlgoals_rs


@pytest.fixture(scope="module")
def play(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tabletop") / "play"
    flags = ["--preset", "tabletop-play", "--episodes", "2", "--val-episodes", "1", "--steps", "60"]
    nlgoals_rs.gen_dataset_main([*flags, "--cameras", "rgb_static,depth_static", "--out", str(out), "--quiet"])
    return out


def decoded_shards(ds: Path):
    """Every shard's episodes and images, decoded by the official reader."""
    for path in sorted(ds.glob("*.mcap")):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            meta = {m.name: m.metadata for m in reader.iter_metadata()}["nlgoals"]
            episodes, images = [], {}
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                if channel.topic == "/episodes":
                    assert schema.name == "nlgoals.TabletopEpisode"
                    episodes.append(decoded)
                else:
                    assert schema.name == "foxglove.RawImage"
                    images.setdefault(channel.topic, []).append((message.log_time, decoded))
            yield meta, episodes, images


def starts_from_its_reset(env: nlgoals_rs.TabletopEnv, seed: int, robot0: np.ndarray, scene0: np.ndarray) -> bool:
    """Whether a play episode starts where ``env.reset(seed)`` does (then ``env`` is there).

    Otherwise it must start from a layout like CALVIN's evaluation starts (``PlayConfig::eval_start``,
    half the episodes by default): the arm at rest, each block on one of CALVIN's fixed spots, upright,
    yaw in pi/2 +- pi/8, the door and drawer at either end.
    """
    from nlgoals.eval import chains

    obs = env.reset(seed=seed)
    if np.array_equal(obs["scene_obs"], scene0):
        np.testing.assert_array_equal(obs["robot_obs"], robot0)
        return True
    # (The arm at rest sags a few 1e-5 rad onto its motors in reset's physics step.)
    np.testing.assert_allclose(np.delete(robot0, 6), np.delete(chains.NEUTRAL_ROBOT_OBS, 6), atol=1e-4)
    spots = [*chains.TABLE_SPOTS, *chains.SLIDER_SPOTS.values()]
    for k in chains.BLOCK_OFFSET.values():
        assert any(np.abs(scene0[k : k + 2] - np.array(p[:2])).max() < 2e-3 for p in spots), scene0[k : k + 6]
        assert abs(scene0[k + 3]) < 0.01 and abs(scene0[k + 4]) < 0.01
        assert chains.YAW_RANGE[0] - 0.01 < scene0[k + 5] < chains.YAW_RANGE[1] + 0.01
    assert min(abs(scene0[0]), abs(scene0[0] - chains.SLIDE_LEFT)) < 1e-3
    assert min(abs(scene0[1]), abs(scene0[1] - chains.DRAWER_OPEN)) < 1e-3
    return False


def test_the_official_reader_decodes_tabletop_shards(play):
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    env = nlgoals_rs.TabletopEnv(cameras=True)
    seen = from_reset = 0
    for meta, episodes, images in decoded_shards(play):
        assert json.loads(meta["image_topics"]) == ["/rgb_static", "/depth_static"]
        assert set(images) == {"/rgb_static", "/depth_static"}
        for ep in episodes:
            k = ep.length
            robot = np.array(ep.robot_obs).reshape(k + 1, 15)
            scene = np.array(ep.scene_obs).reshape(k + 1, 24)
            assert np.array(ep.rel_actions).reshape(k, 7).shape == (60, 7) and ep.level == "play"
            # Absolute actions are the next state's TCP pose and the gripper command.
            actions = np.array(ep.actions).reshape(k, 7)
            np.testing.assert_array_equal(actions[:, :6], robot[1:, :6])
            # The episode starts where the env's reset from its seed does, frames included, or from an
            # evaluation-like layout (whose frames the env cannot redraw without the play's draws).
            t0 = ep.index * 10_000_000_000
            rgb = [d for t, d in images["/rgb_static"] if t0 <= t < t0 + 10_000_000_000]
            depth = [d for t, d in images["/depth_static"] if t0 <= t < t0 + 10_000_000_000]
            assert len(rgb) == len(depth) == k + 1
            official = RawImage.FromString(rgb[0].SerializeToString())
            assert (official.width, official.height, official.encoding, official.step) == (200, 200, "rgb8", 600)
            assert depth[0].encoding == "32FC1"
            seen += 1
            if not starts_from_its_reset(env, ep.seed, robot[0], scene[0]):
                continue
            obs = env.observation()
            frame = np.frombuffer(rgb[0].data, np.uint8).reshape(200, 200, 3)
            np.testing.assert_array_equal(frame, obs["rgb_static"])
            np.testing.assert_array_equal(np.frombuffer(depth[0].data, "<f4").reshape(200, 200), obs["depth_static"])
            from_reset += 1
    assert seen == 3 and from_reset >= 1


def test_manifest_statistics_are_the_training_episodes(play):
    manifest = json.loads((play / "manifest.json").read_text())
    rows = []
    for meta, episodes, _ in decoded_shards(play):
        if meta["split"] == "train":
            rows += [np.array(ep.robot_obs).reshape(-1, 15) for ep in episodes]
    robot = np.concatenate(rows)
    stats = manifest["statistics"]
    assert stats["states"] == len(robot) == 2 * 61
    np.testing.assert_allclose(stats["robot_obs"]["mean"], robot.mean(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(stats["robot_obs"]["std"], robot.std(0), rtol=1e-9, atol=1e-9)


def test_the_babyai_reader_says_what_a_tabletop_dataset_holds(play):
    with pytest.raises(Exception, match=r"nlgoals\.TabletopEpisode episodes, not nlgoals\.Episode"):
        nlgoals_rs.Dataset(play)[0]


def test_bad_tabletop_flags_name_the_flag(tmp_path):
    with pytest.raises(ValueError, match='unknown camera "thermal"'):
        nlgoals_rs.gen_dataset_main(["--preset", "tabletop-play", "--cameras", "thermal", "--out", str(tmp_path)])


def test_tabletop_dataset_reads_what_the_official_reader_decodes(play):
    import pickle

    ds = nlgoals_rs.TabletopDataset(play)
    assert len(ds) == 3 and ds.tasks == ["play"] and ds.cameras == ["rgb_static", "depth_static"]
    assert ds.manifest["statistics"]["states"] == 122
    np.testing.assert_array_equal(ds.info()["split"], [0, 0, 1])
    episodes = [ep for _, eps, _ in decoded_shards(play) for ep in eps]
    for i, official in enumerate(episodes):
        ep = ds[i]
        assert (ep["index"], ep["seed"], ep["length"]) == (official.index, official.seed, 60)
        np.testing.assert_array_equal(ep["robot_obs"], np.array(official.robot_obs).reshape(61, 15))
        np.testing.assert_array_equal(ep["rel_actions"], np.array(official.rel_actions).reshape(60, 7))
        assert [w["task"] for w in ep["windows"]] == list(official.ann_task)
        assert [a["task"] for a in ep["attempts"]] == list(official.seg_task)
    env = nlgoals_rs.TabletopEnv(cameras=True)
    # An episode that starts from its seed's reset (the others start from evaluation-like layouts).
    i = next(
        i for i in range(3) if starts_from_its_reset(env, ds[i]["seed"], ds[i]["robot_obs"][0], ds[i]["scene_obs"][0])
    )
    obs = env.observation()
    frames = ds.frames(i)
    assert frames.shape == (61, 200, 200, 3) and frames.dtype == np.uint8
    np.testing.assert_array_equal(frames[0], obs["rgb_static"])
    depth = ds.frames(i, "depth_static", 0, 2)
    assert depth.shape == (2, 200, 200) and depth.dtype == np.float32
    np.testing.assert_array_equal(depth[0], obs["depth_static"])
    assert len(pickle.loads(pickle.dumps(ds))) == 3
    with pytest.raises(ValueError, match='camera "rgb_gripper" is not stored'):
        ds.frames(0, "rgb_gripper")
    with pytest.raises(ValueError, match='camera "thermal" is not one of'):
        ds.frames(0, "thermal")
    with pytest.raises(IndexError, match=r"frames 50\.\.70 out of range"):
        ds.frames(0, start=50, stop=70)
    with pytest.raises(IndexError, match="episode 3 out of range"):
        ds[3]


def test_tabletop_dataset_refuses_a_babyai_dataset(tmp_path):
    out = tmp_path / "babyai"
    nlgoals_rs.gen_dataset_main(["--preset", "babyai-small", "--episodes", "4", "--val-episodes", "0", "--shards", "1",
                                 "--out", str(out), "--quiet"])  # fmt: skip
    with pytest.raises(nlgoals_rs.DatasetError, match=r"holds nlgoals\.Episode episodes, not tabletop ones"):
        nlgoals_rs.TabletopDataset(out)
