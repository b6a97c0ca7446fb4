"""BabyAI datasets in Minari's format, both ways: ``nlgoals export-minari`` writes a ``gen-dataset``
dataset as Minari datasets (the format offline-RL users load Minigrid data with,
``minari.load_dataset``), and ``nlgoals import-minari`` rebuilds the dataset from them.

A Minari dataset has one env, and a ``gen-dataset`` dataset mixes levels, so each level gets its own
Minari dataset: ``nlgoals/<level>/<name>-v0`` (for example
``nlgoals/Custom-GoToObjK/babyai-small-v0``). Its env spec is our Gymnasium id ``nlgoals/<level>``
with the dataset's confound in its kwargs, so ``recover_environment()`` builds the env the
episodes came from. In each episode:

- ``observations``: Minigrid's ``image`` (V, V, 3), ``direction`` and ``mission`` for each of the
  episode's states. They are made by replaying the stored actions from the stored seed.
- ``actions``, ``rewards``, ``terminations`` (the verifier's success on the last step),
  ``truncations``.
- ``infos``: the stored states as they are, ``grid`` (W, H, 3), ``agent_pos``, ``agent_dir`` and
  ``carrying``. The replay is checked against them.
- Episode metadata: ``seed``, and ``nlgoals``, a JSON object of the fields our reader gives that are
  not per step (mission, paraphrase, level, task, split, index, retries, success, max_steps,
  post_action, post_reward). One attribute rather than eleven: HDF5 attributes cost a third of
  the export's time.

Each dataset's metadata also holds the generator configuration (``nlgoals_config``). Data are stored
raw (hdf5, no JPEG), so nothing is lost: the import places every episode where that
configuration's plan puts it, and the shards it writes hold the same episodes as the original's.
Minari datasets written by others hold no full states or seeds and cannot be imported.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import warnings
from pathlib import Path

import numpy as np
from tqdm import tqdm

import nlgoals_rs

#: Episodes written to the HDF5 file at once.
CHUNK = 512
#: Per-episode fields kept in the episode metadata's ``nlgoals`` JSON object.
METADATA_FIELDS = (
    "mission",
    "paraphrase",
    "level",
    "task",
    "split",
    "index",
    "retries",
    "success",
    "max_steps",
    "post_action",
    "post_reward",
)


class MinariFormatError(ValueError):
    """A dataset cannot be exported or imported (the message says which and why)."""


def dataset_id(level: str, name: str) -> str:
    """The Minari id of ``level``'s part of the dataset called ``name``."""
    env_name = level.rsplit("-v", 1)[0]
    return f"nlgoals/{env_name}/{name}-v0"


def _world(source: Path) -> dict:
    manifest = source / "manifest.json"
    if not manifest.exists():
        raise MinariFormatError(f"{source}: no manifest.json (not a finished gen-dataset directory)")
    config = json.loads(manifest.read_text()).get("config", {})
    world = config.get("world", {})
    if "babyai" not in world:
        raise MinariFormatError(f"{manifest}: not a BabyAI dataset (world {sorted(world)})")
    return world["babyai"]


def _env_spec(level: str, confound):
    import gymnasium

    import nlgoals_rs.gymnasium_env  # noqa: F401  (registers the nlgoals/ ids)

    spec = gymnasium.spec(f"nlgoals/{level}")
    kwargs = {**spec.kwargs, "confound": [list(p) for p in confound] if confound else None}
    return dataclasses.replace(spec, kwargs=kwargs)


def replay(ep: dict, confound) -> dict:
    """Minigrid's observations of an episode, replayed from its seed, checked against its states."""
    env = nlgoals_rs.make(ep["level"], seed=int(ep["seed"]), confound=confound or None)
    where = f"episode {ep['split']} {ep['index']} ({ep['level']}, seed {ep['seed']})"
    if not np.array_equal(env.grid_encoding(), ep["grids"][0]):
        raise MinariFormatError(f"{where}: its seed does not regenerate its first state")
    actions = np.asarray(ep["actions"], np.int64)
    view = env.agent_view_size
    images = np.empty((len(actions) + 1, view, view, 3), np.uint8)
    images[0] = env.observation()["image"]
    rewards, terminated, truncated = env.step_many(actions, images[1:])
    if not (
        np.array_equal(env.grid_encoding(), ep["grids"][-1]) and tuple(env.agent_pos) == tuple(ep["agent_pos"][-1])
    ):
        raise MinariFormatError(f"{where}: replaying its actions does not end in its last state")
    if not np.allclose(rewards, ep["rewards"]):
        raise MinariFormatError(f"{where}: replayed rewards differ from the stored ones")
    return {"images": images, "terminated": terminated, "truncated": truncated}


def _buffer(ep: dict, replayed: dict):
    from minari.data_collector import EpisodeBuffer

    n = len(ep["actions"])
    return EpisodeBuffer(
        seed=int(ep["seed"]),
        observations={
            "image": replayed["images"],
            "direction": np.asarray(ep["agent_dir"], np.int64),
            "mission": [ep["mission"]] * (n + 1),
        },
        actions=np.asarray(ep["actions"], np.int64),
        rewards=np.asarray(ep["rewards"], np.float64),
        terminations=np.asarray(replayed["terminated"], bool),
        truncations=np.asarray(replayed["truncated"], bool),
        infos={
            "grid": np.asarray(ep["grids"], np.uint8),
            "agent_pos": np.asarray(ep["agent_pos"], np.int64),
            "agent_dir": np.asarray(ep["agent_dir"], np.int64),
            "carrying": np.asarray(ep["carrying"], np.int64),
        },
    )


def _metadata(ep: dict) -> dict:
    fields = {f: ep[f] for f in METADATA_FIELDS}
    fields["post_reward"] = None if fields["post_reward"] is None else float(fields["post_reward"])
    return {"nlgoals": json.dumps(fields)}


def episode_fields(meta: dict) -> dict:
    """The fields ``export-minari`` keeps in an episode's metadata (``get_episode_metadata``'s dict)."""
    return json.loads(meta["nlgoals"])


def _export_level(source: str, level: str, split: str | None, ident: str, config: str, provenance: str) -> int:
    """Write ``level``'s episodes of ``source`` as the Minari dataset ``ident``; returns their count."""
    import minari

    from nlgoals_rs.gymnasium_env import MISSION_CHARSET, MISSION_MAX_LENGTH

    world = _world(Path(source))
    confound = [tuple(p) for p in world.get("confound") or []]
    ds = nlgoals_rs.Dataset(source)
    part = ds.filter(split=split, levels=[level]) if split else ds.filter(levels=[level])
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"`(author_email|eval_env)` is set to None", category=UserWarning)
        dataset = minari.create_dataset_from_buffers(
            ident,
            [],
            env=_env_spec(level, confound),
            algorithm_name="BabyAI bot (nlgoals_rs gen-dataset, Minigrid's bot)",
            author="nlgoals export-minari",
            code_permalink=provenance,
            description=f"{level} episodes of the gen-dataset dataset {Path(source).name} (nlgoals export-minari)",
            data_format="hdf5",
            jpeg_encoding=False,
        )
    dataset.storage.update_metadata({"nlgoals_config": config, "nlgoals_complete": False})
    for lo in range(0, len(part), CHUNK):
        eps = [part[i] for i in range(lo, min(lo + CHUNK, len(part)))]
        for ep in eps:
            m = ep["mission"]
            if len(m) > MISSION_MAX_LENGTH or not set(m) <= set(MISSION_CHARSET):
                raise MinariFormatError(
                    f"episode {ep['split']} {ep['index']}: mission {m!r} is not printable ASCII of at most "
                    f"{MISSION_MAX_LENGTH} characters (the env's mission space)"
                )
        buffers = [_buffer(ep, replay(ep, confound)) for ep in eps]
        first = dataset.total_episodes
        dataset.update_dataset_from_buffer(buffers)
        dataset.storage.update_episode_metadata([_metadata(ep) for ep in eps], range(first, first + len(eps)))
    dataset.storage.update_metadata({"nlgoals_complete": True})
    return len(part)


def export_minari(
    source: str | os.PathLike,
    name: str,
    *,
    split: str | None = None,
    workers: int = 0,
    progress: bool = True,
) -> list[str]:
    """Write ``source``'s episodes (of ``split``: "train", "val" or None for both) as one Minari
    dataset per level, under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``), levels in
    parallel on ``workers`` processes (0: one per core); returns their ids. Resumable: a level's
    finished dataset from the same source and split is kept, an unfinished one is written again; a
    finished dataset of another source or split under the same id is refused, not overwritten."""
    import minari
    from minari.namespace import create_namespace, list_local_namespaces

    source = Path(source)
    _world(source)
    manifest = json.loads((source / "manifest.json").read_text())
    provenance = f"nlgoals-rs {manifest.get('crate_version')} (git {manifest.get('git_revision')})"
    config = json.dumps(manifest["config"], sort_keys=True)
    if split not in (None, "train", "val"):
        raise MinariFormatError(f"split must be 'train', 'val' or None, got {split!r}")
    ds = nlgoals_rs.Dataset(source)
    info = ds.info()
    chosen = info["split"] == {"train": 0, "val": 1}[split] if split else np.ones(len(ds), bool)
    counts = {ds.tasks[t]: int(n) for t, n in zip(*np.unique(info["task"][chosen], return_counts=True), strict=True)}
    ids = {level: dataset_id(level, name) for level in sorted(counts)}
    existing = set(minari.list_local_datasets())
    todo = []
    for level, ident in ids.items():
        if ident in existing:
            meta = minari.load_dataset(ident).storage.metadata
            finished = meta.get("nlgoals_complete") is True
            same = meta.get("nlgoals_config") == config and meta.get("total_episodes") == counts[level]
            if finished and same:
                continue  # done by an earlier run
            if finished:
                raise MinariFormatError(
                    f"Minari dataset {ident} exists already, from another dataset or split; delete it or choose "
                    "another name"
                )
            minari.delete_dataset(ident)  # an interrupted run's: write it again
        todo.append(level)
    for level in todo:  # namespaces first, so that parallel writers do not race to create them
        namespace = ids[level].rsplit("/", 1)[0]
        for k in range(1, namespace.count("/") + 2):
            ns = "/".join(namespace.split("/")[:k])
            if ns not in list_local_namespaces():
                create_namespace(ns)
    bar = tqdm(total=sum(counts.values()), desc="export-minari", unit="episode", disable=not progress)
    bar.update(sum(counts[lv] for lv in ids if lv not in todo))
    jobs = [(str(source), level, split, ids[level], config, provenance) for level in todo]
    n = min(workers or os.cpu_count() or 1, max(len(jobs), 1))
    if n <= 1:
        for job in jobs:
            bar.update(_export_level(*job))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(n, mp_context=mp.get_context("spawn")) as pool:
            for done in as_completed([pool.submit(_export_level, *job) for job in jobs]):
                bar.update(done.result())
    bar.close()
    return list(ids.values())


def _from_minari(episode, meta: dict) -> dict:
    """An episode as ``Dataset.__getitem__`` gives it (what the import writes), from Minari's."""
    infos = episode.infos
    return {
        "grids": np.ascontiguousarray(infos["grid"], np.uint8),
        "agent_pos": np.ascontiguousarray(infos["agent_pos"], np.uint8),
        "agent_dir": np.ascontiguousarray(infos["agent_dir"], np.uint8),
        "carrying": np.ascontiguousarray(infos["carrying"], np.uint8),
        "actions": np.ascontiguousarray(episode.actions, np.uint8),
        "rewards": np.ascontiguousarray(episode.rewards, np.float32),
        "seed": int(meta["seed"]),
        **episode_fields(meta),
    }


def import_minari(name: str, out: str | os.PathLike, *, workers: int = 0, progress: bool = True) -> dict:
    """Rebuild the ``gen-dataset`` dataset that ``export-minari`` wrote as ``nlgoals/*/<name>-v0``
    (every level, both splits) into ``out``; returns the run report."""
    import re

    import minari

    pattern = re.compile(rf"nlgoals/[^/]+/{re.escape(name)}-v0")
    ids = sorted(i for i in minari.list_local_datasets() if pattern.fullmatch(i))
    if not ids:
        raise MinariFormatError(f"no Minari datasets nlgoals/<level>/{name}-v0 here (export-minari writes them)")
    configs, episodes = set(), []
    for i in tqdm(ids, desc="import-minari", unit="level", disable=not progress):
        data = minari.load_dataset(i)
        config = data.storage.metadata.get("nlgoals_config")
        if config is None:
            raise MinariFormatError(
                f"{i}: not written by nlgoals export-minari (no nlgoals_config); a dataset's shards hold each "
                "episode's full states and seed, which other Minari datasets do not have"
            )
        configs.add(config)
        metas = data.storage.get_episode_metadata(range(data.total_episodes))
        episodes += [_from_minari(ep, meta) for ep, meta in zip(data.iterate_episodes(), metas, strict=True)]
    if len(configs) != 1:
        raise MinariFormatError(f"{', '.join(ids)} come from {len(configs)} different gen-dataset configurations")
    config = configs.pop()
    planned = json.loads(config)
    want = planned["train_episodes"] + planned["val_episodes"]
    if len(episodes) != want:
        raise MinariFormatError(
            f"{len(episodes)} episodes in {len(ids)} Minari datasets, but their configuration plans {want} "
            f"({planned['train_episodes']} train, {planned['val_episodes']} val): export both splits "
            "(export-minari --split both) and every level"
        )
    return nlgoals_rs.import_babyai_dataset(config, Path(out), episodes, workers=workers)


def add_arguments(p) -> None:
    """``nlgoals export-minari`` flags."""
    p.add_argument("dataset", help="a BabyAI dataset directory (gen-dataset)")
    p.add_argument("name", help="dataset name: each level's part becomes nlgoals/<level>/<name>-v0")
    p.add_argument("--split", choices=["train", "val", "both"], default="train", help="which episodes (default train)")
    p.add_argument("--workers", type=int, default=0, help="levels written in parallel processes (0: one per core)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=_run)


def _run(args) -> int:
    split = None if args.split == "both" else args.split
    try:
        ids = export_minari(args.dataset, args.name, split=split, workers=args.workers, progress=not args.no_progress)
    except (MinariFormatError, nlgoals_rs.DatasetError) as e:
        print(f"nlgoals export-minari: {e}", file=sys.stderr)
        return 2
    print("\n".join(ids))
    return 0


def add_import_arguments(p) -> None:
    """``nlgoals import-minari`` flags."""
    p.add_argument("name", help="the name given to export-minari: reads every nlgoals/<level>/<name>-v0")
    p.add_argument("out", help="output dataset directory (gen-dataset's layout)")
    p.add_argument("--workers", type=int, default=0, help="threads writing shards (0: every core)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=_run_import)


def _run_import(args) -> int:
    try:
        report = import_minari(args.name, args.out, workers=args.workers, progress=not args.no_progress)
    except (MinariFormatError, ValueError) as e:
        print(f"nlgoals import-minari: {e}", file=sys.stderr)
        return 2
    print(json.dumps(report))
    return 0
