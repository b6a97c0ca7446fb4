"""Write the fuzz targets' seed corpora (crates/fuzz/corpus/<target>/): small, real inputs of each
reader and parser, built with our own generator. Rerun after a shard format change:

    .venv/bin/python crates/fuzz/make_corpus.py
"""

from __future__ import annotations

import json
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np

import nlgoals_rs

HERE = Path(__file__).parent / "corpus"


def write(target: str, name: str, data: bytes) -> None:
    d = HERE / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def chunks(mcap: bytes) -> list[bytes]:
    """The chunk records (opcode 0x06) of an MCAP file, each as its own bytes."""
    out, at = [], 8  # after the magic
    while at + 9 <= len(mcap):
        op, n = mcap[at], struct.unpack_from("<Q", mcap, at + 1)[0]
        if op == 0x06:
            out.append(mcap[at : at + 9 + n])
        if op == 0x02:  # footer
            break
        at += 9 + n
    return out


def main() -> None:
    shutil.rmtree(HERE, ignore_errors=True)
    with tempfile.TemporaryDirectory() as tmp:
        babyai, play = Path(tmp) / "babyai", Path(tmp) / "play"
        # The manifest target's own dataset: the same flags as `small_dataset()` in src/lib.rs.
        nlgoals_rs.gen_dataset_main(["--levels", "BabyAI-GoToLocal-v0", "--episodes", "4", "--val-episodes", "2",
                                     "--quiet", "--out", str(babyai)])  # fmt: skip
        play_flags = ["--preset", "tabletop-play", "--episodes", "1", "--val-episodes", "0", "--steps", "6"]
        nlgoals_rs.gen_dataset_main([*play_flags, "--cameras", "rgb_gripper", "--quiet", "--out", str(play)])
        frames = Path(tmp) / "frames"
        nlgoals_rs.gen_dataset_main(["--levels", "BabyAI-GoToObj-v0", "--episodes", "2", "--val-episodes", "0",
                                     "--frames", "1", "--quiet", "--out", str(frames)])  # fmt: skip
        shards = {
            "babyai": sorted(babyai.glob("*.mcap"))[-1],
            "tabletop": sorted(play.glob("*.mcap"))[0],
            "frames": sorted(frames.glob("*.mcap"))[0],
        }
        for name, path in shards.items():
            data = path.read_bytes()
            write("shard", f"{name}.mcap", data)
            for k, c in enumerate(chunks(data)[:2]):
                write("chunk", f"{name}-{k}.bin", c)
        manifest = (babyai / "manifest.json").read_text()
        write("manifest", "babyai.json", manifest.encode())
        m = json.loads(manifest)
        write("gen_config", "babyai.json", json.dumps(m["config"]).encode())
        tabletop = json.loads((play / "manifest.json").read_text())["config"]
        write("gen_config", "tabletop.json", json.dumps(tabletop).encode())
    argvs = {
        "babyai": ["--levels", "BabyAI-GoToLocal-v0,Custom-GoToObjK-v0", "--episodes", "100", "--shards", "4",
                   "--confound", "key:red", "--decorrelate", "--out", "x"],
        "preset": ["--preset", "babyai-small", "--paraphrase", "--frames", "4", "--out", "x"],
        "tabletop": ["--preset", "tabletop-lang", "--steps", "90", "--cameras", "rgb_static,depth_static",
                     "--out", "x"],
        "parts": ["--preset", "babyai-play", "--part", "1", "--num-parts", "3", "--workers", "2", "--out", "x"],
    }  # fmt: skip
    for name, argv in argvs.items():
        write("gen_args", f"{name}.txt", "\0".join(argv).encode())
    # level_options: level index, pair count, (type, colour) pairs, flags, [max_steps], view, seed, actions.
    levels = nlgoals_rs.level_ids()
    for name, level, pairs, flags in [
        ("plain", "BabyAI-GoToLocal-v0", [], 0),
        ("confound", "Custom-GoToObjK-v0", [(5, 0)], 0),
        ("decorrelate", "Custom-GoToColorR-v0", [(5, 0)], 1),
        ("reject", "Custom-GoToColorR-v0", [(5, 0), (6, 2)], 3),
        ("steps", "BabyAI-BossLevel-v0", [], 4 | 8),
    ]:
        data = struct.pack("<HB", levels.index(level), len(pairs)) + bytes(b for p in pairs for b in p) + bytes([flags])
        if flags & 4:
            data += struct.pack("<H", 30)
        data += bytes([7, 3]) + bytes([2, 2, 0, 2, 1, 2, 3, 2])
        write("level_options", f"{name}.bin", data)
    env = nlgoals_rs.TabletopEnv()
    for seed in (0, 1):
        obs = env.reset(seed=seed)
        actions = np.array([[0.5, 0, 0, 0, 0, 0, 1], [*obs["robot_obs"][:6], -1], [0, 0, -1, 0, 0, 0.2, -1],
                            [0.4, 0.0, 0.6, np.pi, 0, np.pi / 2, 1]])  # fmt: skip
        data = np.concatenate([obs["robot_obs"], obs["scene_obs"], actions.ravel()]).astype("<f8").tobytes()
        write("reset_to_state", f"seed{seed}.bin", data)


if __name__ == "__main__":
    main()
