"""Tabletop datasets: shards the official ``mcap`` reader decodes with the embedded schemas, camera
frames that are valid Foxglove images equal to the Python env's, episodes that start where
``TabletopEnv.reset(seed)`` starts, and manifest statistics equal to the stored episodes'."""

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


def test_the_official_reader_decodes_tabletop_shards(play):
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    env = nlgoals_rs.TabletopEnv(cameras=True)
    seen = 0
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
            # The episode starts where the env's reset from its seed does, frames included.
            obs = env.reset(seed=ep.seed)
            np.testing.assert_array_equal(obs["robot_obs"], robot[0])
            np.testing.assert_array_equal(obs["scene_obs"], scene[0])
            t0 = ep.index * 10_000_000_000
            rgb = [d for t, d in images["/rgb_static"] if t0 <= t < t0 + 10_000_000_000]
            depth = [d for t, d in images["/depth_static"] if t0 <= t < t0 + 10_000_000_000]
            assert len(rgb) == len(depth) == k + 1
            official = RawImage.FromString(rgb[0].SerializeToString())
            assert (official.width, official.height, official.encoding, official.step) == (200, 200, "rgb8", 600)
            frame = np.frombuffer(rgb[0].data, np.uint8).reshape(200, 200, 3)
            np.testing.assert_array_equal(frame, obs["rgb_static"])
            assert depth[0].encoding == "32FC1"
            np.testing.assert_array_equal(np.frombuffer(depth[0].data, "<f4").reshape(200, 200), obs["depth_static"])
            seen += 1
    assert seen == 3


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
