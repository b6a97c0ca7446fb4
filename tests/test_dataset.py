"""Generated datasets: readable by the official ``mcap`` reader and by protobuf with the embedded
schemas, frames valid ``foxglove.RawImage``s, episodes identical to Minigrid replaying the stored
seed (states, rewards, frames and bot actions), damaged shards clear errors, and the
``nlgoals_rs.Dataset`` API."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from minigrid_bot import minigrid_env, quiet_reset, run_bot

import nlgoals_rs

ROOT = Path(__file__).resolve().parents[1]
STOCK = (
    "BabyAI-GoToObj-v0=1,BabyAI-GoToLocal-v0=1,BabyAI-PickupDist-v0=1,BabyAI-PickupLoc-v0=1,BabyAI-PutNextLocal-v0=1"
)


def gen(out: Path, *flags: str) -> Path:
    nlgoals_rs.gen_dataset_main([*flags, "--out", str(out), "--quiet"])
    return out


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """BabyAISmall in miniature, with paraphrases and 4-pixel frames."""
    out = tmp_path_factory.mktemp("small") / "ds"
    return gen(
        out, "--preset", "babyai-small", "--episodes", "300", "--val-episodes", "60", "--shards", "3",
        "--paraphrase", "--frames", "4",
    )  # fmt: skip


@pytest.fixture(scope="module")
def stock(tmp_path_factory) -> Path:
    """Stock BabyAI levels (which Minigrid has too), no confound."""
    out = tmp_path_factory.mktemp("stock") / "ds"
    return gen(out, "--levels", STOCK, "--episodes", "150", "--val-episodes", "0", "--shards", "2", "--seed", "9")


def shards(ds: Path) -> list[Path]:
    return sorted(ds.glob("*.mcap"))


def test_the_official_reader_decodes_every_shard_with_the_embedded_schemas(small):
    ds = nlgoals_rs.Dataset(small)
    seen = 0
    for path in shards(small):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            meta = {m.name: m.metadata for m in reader.iter_metadata()}["nlgoals"]
            n = int(meta["episodes"])
            assert summary.statistics.channel_message_counts[1] == n
            assert len(summary.chunk_indexes) == n + 1  # schemas/channels, then one per episode
            (index,) = [a for a in reader.iter_attachments() if a.name == "episode_index"]
            rows = np.frombuffer(
                index.data, dtype=[("offset", "<u8"), ("length", "<u4"), ("task", "<u2"), ("flags", "<u2")]
            )
            assert len(rows) == n
            chunk_starts = {c.chunk_start_offset for c in summary.chunk_indexes}
            assert set(rows["offset"]) <= chunk_starts
            first = int(meta["first_episode"])
            base = 0 if meta["split"] == "train" else len(ds.filter(split="train"))
            for schema, _channel, _message, decoded in reader.iter_decoded_messages(topics=["/episodes"]):
                assert schema.name == "nlgoals.Episode" and schema.encoding == "protobuf"
                k = decoded.index - first
                ours = ds[base + decoded.index]
                assert decoded.split == meta["split"] == ours["split"]
                assert decoded.mission == ours["mission"] and decoded.paraphrase == ours["paraphrase"]
                assert (decoded.task, decoded.length) == (rows["task"][k], rows["length"][k])
                assert decoded.level == ours["level"] and decoded.seed == ours["seed"]
                grids = np.frombuffer(decoded.grids, np.uint8).reshape(-1, decoded.width, decoded.height, 3)
                np.testing.assert_array_equal(grids, ours["grids"])
                np.testing.assert_array_equal(np.frombuffer(decoded.actions, np.uint8), ours["actions"])
                np.testing.assert_allclose(decoded.rewards, ours["rewards"])
                assert decoded.post_action == 6 and decoded.HasField("post_reward")
                seen += 1
    assert seen == len(ds) == 360


def test_frames_are_valid_foxglove_raw_images_equal_to_the_re_rendered_states(small):
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    ds = nlgoals_rs.Dataset(small)
    with open(shards(small)[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        schema = next(s for s in reader.get_summary().schemas.values() if s.name == "foxglove.RawImage")
        # Our descriptor declares exactly Foxglove's fields.
        from google.protobuf import descriptor_pb2

        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        official_file = descriptor_pb2.FileDescriptorProto()
        RawImage.DESCRIPTOR.file.CopyToProto(official_file)

        def fields(message):
            return {f.name: (f.number, f.type, f.label, f.type_name) for f in message.field}

        (official,) = [m for m in official_file.message_type if m.name == "RawImage"]
        assert (fds.file[-1].package, fds.file[-1].message_type[0].name) == (official_file.package, "RawImage")
        assert fields(fds.file[-1].message_type[0]) == fields(official)
        frames = {}
        for _, _channel, message, decoded in reader.iter_decoded_messages(topics=["/frames"]):
            official_msg = RawImage.FromString(message.data)
            assert (official_msg.width, official_msg.encoding) == (decoded.width, "rgb8")
            assert official_msg.step == 3 * official_msg.width
            frames.setdefault(message.log_time // 10_000_000_000, []).append(
                np.frombuffer(official_msg.data, np.uint8).reshape(official_msg.height, official_msg.width, 3)
            )
    assert len(frames) == 100
    for i in (0, 17, 99):
        np.testing.assert_array_equal(np.stack(frames[i]), ds.render(i, tile_size=4))


def test_episodes_equal_minigrid_replaying_the_stored_seed(stock):
    ds = nlgoals_rs.Dataset(stock)
    assert ds.tasks == [s.split("=")[0] for s in STOCK.split(",")]
    for i in range(len(ds)):
        ep = ds[i]
        env = minigrid_env(ep["level"])
        quiet_reset(env, ep["seed"])
        assert env.mission == ep["mission"]
        reference = run_bot(env)  # Minigrid's own bot, from the same seed
        assert reference.actions == list(ep["actions"]), ep["level"]
        np.testing.assert_allclose(reference.rewards, ep["rewards"], rtol=1e-6)
        quiet_reset(env, ep["seed"])
        frames = ds.render(i, tile_size=6)
        for t in range(len(ep["actions"]) + 1):
            np.testing.assert_array_equal(env.grid.encode(), ep["grids"][t])
            assert tuple(env.agent_pos) == tuple(ep["agent_pos"][t]) and env.agent_dir == ep["agent_dir"][t]
            carried = env.carrying.encode() if env.carrying else (0, 0, 0)
            assert tuple(carried) == tuple(ep["carrying"][t])
            np.testing.assert_array_equal(env.get_frame(highlight=False, tile_size=6), frames[t])
            if t < len(ep["actions"]):
                env.step(int(ep["actions"][t]))


def test_batches_pad_by_repeating_and_follow_both_conventions(small):
    ds = nlgoals_rs.Dataset(small)
    idx = np.array([0, 5, 9, -1])
    b = ds.batch(idx, tile_size=5)
    lens = b["seq_lens"]
    s = lens.max()
    assert b["frames"].shape == (4, s, 40, 40, 3) and b["actions"].shape == (4, s)
    for k, i in enumerate(idx):
        ep, frames = ds[int(i)], ds.render(int(i), tile_size=5)
        n = len(ep["actions"])
        assert lens[k] == n + 1 == b["length"][k] + 1
        np.testing.assert_array_equal(b["frames"][k, : n + 1], frames)
        assert (b["frames"][k, n + 1 :] == frames[-1]).all()
        assert list(b["actions"][k, :n]) == list(ep["actions"]) and (b["actions"][k, n:] == 6).all()
        assert b["rewards"][k, n] == np.float32(ep["post_reward"])
        assert (b["directions"][k, : n + 1] == ep["agent_dir"]).all()
        assert b["text"][k] == ep["mission"]
    states = ds.batch(idx, tile_size=5, convention="states", text="paraphrase")
    for k in range(4):
        n = b["length"][k]
        assert (states["actions"][k, n:] == -1).all() and (states["rewards"][k, n:] == 0).all()
    assert states["text"] == [ds[int(i)]["paraphrase"] for i in idx]
    fl = ds.batch(idx, tile_size=5, frames="first_last")
    assert fl["frames"].shape == (4, 2, 40, 40, 3) and "actions" not in fl
    for k, i in enumerate(idx):
        frames = ds.render(int(i), tile_size=5)
        np.testing.assert_array_equal(fl["frames"][k], frames[[0, -1]])


def test_batches_render_into_a_reused_buffer(small):
    ds = nlgoals_rs.Dataset(small)
    idx = np.array([1, 2, 3])
    fresh = ds.batch(idx, tile_size=3)
    s = fresh["frames"].shape[1]
    out = np.zeros((3, s + 4, 24, 24, 3), np.uint8)
    b = ds.batch(idx, tile_size=3, out=out)
    assert b["frames"] is out and b["actions"].shape == (3, s + 4)
    np.testing.assert_array_equal(out[:, :s], fresh["frames"])
    assert (out[:, s:] == out[:, s - 1 : s]).all()
    assert (b["seq_lens"] == fresh["seq_lens"]).all()
    fl = np.zeros((3, 2, 24, 24, 3), np.uint8)
    assert ds.batch(idx, tile_size=3, frames="first_last", out=fl)["frames"] is fl
    for bad in [np.zeros((3, s - 1, 24, 24, 3), np.uint8), np.zeros((2, s, 24, 24, 3), np.uint8), out[:, ::2]]:
        with pytest.raises(ValueError, match="out"):
            ds.batch(idx, tile_size=3, out=bad)


def test_frame_size_batches_mixed_grid_sizes(tmp_path):
    levels = "BabyAI-PickupDist-v0,BabyAI-GoToObj-v0"
    out = gen(tmp_path / "mixed", "--levels", levels, "--episodes", "40", "--val-episodes", "0", "--shards", "1")
    ds = nlgoals_rs.Dataset(out)
    sizes = {ds[i]["grids"].shape[1] for i in range(len(ds))}
    assert sizes == {7, 8}
    with pytest.raises(ValueError, match="frame_size"):
        ds.batch(np.arange(len(ds)), tile_size=4)
    b = ds.batch(np.arange(len(ds)), frame_size=224, frames="first_last")
    assert b["frames"].shape == (40, 2, 224, 224, 3)
    small = ds.batch(np.arange(len(ds)), frame_size=64, frames="first_last")
    for i in range(len(ds)):
        n = ds[i]["grids"].shape[1]
        np.testing.assert_array_equal(b["frames"][i], ds.render(i, tile_size=224 // n)[[0, -1]])
        if n == 7:  # tile 9: 63 pixels, centred in 64 with a black border
            np.testing.assert_array_equal(small["frames"][i, :, :63, :63], ds.render(i, tile_size=9)[[0, -1]])
            assert (small["frames"][i, :, 63] == 0).all() and (small["frames"][i, :, :, 63] == 0).all()
    with pytest.raises(ValueError, match="smaller than"):
        ds.batch(np.arange(3), frame_size=5)


def test_filters_info_and_pickling(small):
    ds = nlgoals_rs.Dataset(small)
    assert len(ds) == 360 and ds.tasks[0] == "Custom-GoToObjK-v0"
    val = ds.filter(split="val")
    assert len(val) == 60 and all(val[i]["split"] == "val" for i in range(len(val)))
    keys = ds.filter(levels=["Custom-GoToObjK-v0"])
    assert all(keys[i]["task"] == 0 for i in range(len(keys)))
    both = ds.filter(split="train", tasks=[0, 3])
    info = ds.info()
    expect = ((info["split"] == 0) & np.isin(info["task"], [0, 3])).sum()
    assert len(both) == expect and set(both.info()["task"]) == {0, 3}
    assert len(both.filter(tasks=[0])) == (both.info()["task"] == 0).sum()
    again = pickle.loads(pickle.dumps(both))
    assert len(again) == len(both) and again[3]["seed"] == both[3]["seed"]
    m = ds.manifest
    assert m["splits"]["train"]["episodes"] == 300 and m["config"]["world"]["babyai"]["paraphrase"] is True
    assert m["splits"]["train"]["task_histogram"] == np.bincount(info["task"][info["split"] == 0], minlength=6).tolist()
    ds.verify()


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda ds: ds[360], "out of range"),
        (lambda ds: ds.filter(split="test"), "split must be"),
        (lambda ds: ds.filter(levels=["BabyAI-Nope-v0"]), "not in the dataset"),
        (lambda ds: ds.filter(tasks=[6]), "task 6 out of range"),
        (lambda ds: ds.batch(np.array([0]), tile_size=0), "tile_size"),
        (lambda ds: ds.batch(np.array([0]), frames="some"), "frames must be"),
        (lambda ds: ds.batch(np.array([0]), convention="x"), "convention must be"),
        (lambda ds: ds.batch(np.array([], dtype=np.int64)), "empty"),
    ],
)
def test_bad_arguments_are_clear_errors(small, call, message):
    with pytest.raises((ValueError, IndexError), match=message):
        call(nlgoals_rs.Dataset(small))


def test_damaged_shards_raise_dataset_errors_naming_file_and_offset(small, tmp_path):
    src = shards(small)[0]
    data = src.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(nlgoals_rs.DatasetError, match="truncated") as e:
        nlgoals_rs.Dataset(cut)
    assert e.value.path == str(cut) and e.value.offset == len(data) // 2
    assert isinstance(e.value, ValueError)

    good = nlgoals_rs.Dataset(src)
    with open(src, "rb") as f:
        rows = next(a for a in make_reader(f).iter_attachments() if a.name == "episode_index").data
    offset = int(np.frombuffer(rows, "<u8", count=1, offset=16 * 7)[0])  # episode 7's chunk
    flipped = bytearray(data)
    flipped[offset + 70] ^= 0x04
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(flipped))
    ds = nlgoals_rs.Dataset(bad)
    assert ds[6]["seed"] == good[6]["seed"]
    with pytest.raises(nlgoals_rs.DatasetError, match="episode 7") as e:
        ds[7]
    assert e.value.path == str(bad) and e.value.offset == offset
    with pytest.raises(nlgoals_rs.DatasetError, match="episode 7"):
        ds.batch(np.arange(10))
    (tmp_path / "dir").mkdir()
    with pytest.raises(nlgoals_rs.DatasetError, match=r"manifest\.json"):
        nlgoals_rs.Dataset(tmp_path / "dir")


def test_a_changed_shard_fails_verification(small, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(small, copy)
    last = shards(copy)[-1]
    data = bytearray(last.read_bytes())
    data[len(data) // 3] ^= 1
    last.write_bytes(bytes(data))
    with pytest.raises(nlgoals_rs.DatasetError, match="checksum mismatch"):
        nlgoals_rs.Dataset(copy).verify()


def test_bad_generation_flags_name_the_flag(tmp_path):
    for flags, message in [
        (["--preset", "babyai-huge"], "unknown preset"),
        (["--levels", "BabyAI-Nope-v0"], "unknown level"),
        (["--preset", "babyai-small", "--confound", "key"], "type:colour"),
        (["--preset", "babyai-small", "--confound", "key:red,ball:red"], "repeats a type or colour"),
        (["--preset", "babyai-small", "--levels", "BabyAI-GoToObj-v0=-1"], "weight"),
        (["--preset", "babyai-small", "--episodes", "2", "--shards", "3"], "train_shards"),
        (["--preset", "babyai-small", "--bogus"], "unexpected argument"),
    ]:
        with pytest.raises(ValueError, match=message):
            nlgoals_rs.parse_gen_args([*flags, "--out", str(tmp_path)])


def cli_binary() -> Path:
    subprocess.run(["cargo", "build", "--release", "-q", "--bin", "gen-dataset"], cwd=ROOT, check=True)
    return ROOT / "target" / "release" / "gen-dataset"


def test_ray_parts_produce_the_cli_bytes(tmp_path):
    from bounded import run_bounded

    flags = ["--preset", "babyai-play", "--episodes", "700", "--val-episodes", "70", "--shards", "3", "--quiet"]
    cli = tmp_path / "cli"
    subprocess.run([cli_binary(), *flags, "--out", cli], check=True)
    ray_out = tmp_path / "ray"
    # A process of its own, so that a local Ray cluster that never comes up fails this test, not the run.
    launch = "import sys; from nlgoals.gen import main; sys.exit(main(sys.argv[1:]))"
    ray_flags = [*flags, "--out", str(ray_out), "--ray", "--num-parts", "2"]
    run = run_bounded([sys.executable, "-c", launch, *ray_flags], timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    files = sorted(p.name for p in cli.iterdir())
    assert files == sorted(p.name for p in ray_out.iterdir()) and "manifest.json" in files
    for name in files:
        assert (cli / name).read_bytes() == (ray_out / name).read_bytes(), name


@pytest.mark.slow
def test_many_episodes_equal_minigrid_replaying_the_stored_seed(tmp_path):
    out = gen(tmp_path / "ds", "--levels", STOCK, "--episodes", "3000", "--val-episodes", "300", "--shards", "2")
    test_episodes_equal_minigrid_replaying_the_stored_seed(out)


def test_the_launcher_refuses_to_overwrite_and_resumes(tmp_path, capsys):
    from nlgoals.gen import main

    flags = ["--preset", "babyai-small", "--episodes", "50", "--val-episodes", "0", "--shards", "2", "--quiet"]
    out = tmp_path / "ds"
    assert main([*flags, "--out", str(out)]) == 0
    for extra in ([], ["--ray", "--num-parts", "2"]):
        assert main([*flags, "--out", str(out), *extra]) == 2
        assert "--resume" in capsys.readouterr().err
    assert main([*flags, "--out", str(out), "--resume"]) == 0
    assert main([*flags, "--seed", "1", "--out", str(out), "--resume"]) == 2
    assert "fields differing: seed" in capsys.readouterr().err
    assert main(["--help"]) == 0 and "--ray-address" in capsys.readouterr().out
    assert main([*flags, "--out", str(out), "--ray", "--num-parts", "2", "--part", "1"]) == 2
    assert "--part" in capsys.readouterr().err
