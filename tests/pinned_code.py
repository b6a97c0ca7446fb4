"""Other projects' own code at pinned commits, for tests that run it against ours: CALVIN's
(``mees/calvin``, ``mees/calvin_env``) as the client of our env, Minari's test checks
(``Farama-Foundation/Minari``) on our exported datasets. Nothing of it is kept in this repository:
each checkout is fetched from GitHub at test time into a cache directory, ``$NLGOALS_PINNED_DIR``
(default ``~/.cache/nlgoals/pinned``), as ``<repo>-<commit>``. Where the network does not allow the
fetch, the tests that need the code are skipped and the reason names the directory to fill (e.g.
from ``git archive`` of a local clone)."""

from __future__ import annotations

import importlib.util
import io
import os
import sys
import tarfile
import types
import urllib.request
from pathlib import Path

import pytest

#: The commits the tests were written against: mees/calvin's main of 2025-09-08, calvin_env's of
#: 2022-12-23 (the one calvin's submodule points to), Minari's main of 2026 (release 0.5.4's API).
COMMITS = {
    "mees/calvin": "fa03f01f19c65920e18cf37398a9ce859274af76",
    "mees/calvin_env": "797142c588c21e76717268b7b430958dbd13bf48",
    "Farama-Foundation/Minari": "1880118a0d5f67addd30a540316c11fdcb337014",
}
_MARKER = ".nlgoals-commit"


def cache_dir() -> Path:
    return Path(os.environ.get("NLGOALS_PINNED_DIR", Path.home() / ".cache" / "nlgoals" / "pinned"))


def _fetch(repo: str, commit: str, into: Path) -> None:
    url = f"https://codeload.github.com/{repo}/tar.gz/{commit}"
    with urllib.request.urlopen(url, timeout=20) as r:
        data = r.read()
    part = into.with_name(into.name + ".part")
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        members = []
        for m in tar.getmembers():
            _, _, rest = m.name.partition("/")
            if rest:
                m.name = rest
                members.append(m)
        tar.extractall(part, members=members, filter="data")
    (part / _MARKER).write_text(commit + "\n")
    part.rename(into)


#: Why a fetch failed in this process, per repository: later tests skip at once instead of
#: waiting for the network again.
_FAILED: dict[str, str] = {}


def checkout(repo: str) -> Path:
    """The pinned checkout of ``repo`` ("owner/name"), fetched once; skips the test where it cannot be."""
    commit = COMMITS[repo]
    path = cache_dir() / f"{repo.split('/')[1]}-{commit}"
    if repo in _FAILED:
        pytest.skip(_FAILED[repo])
    if not (path / _MARKER).exists():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            _fetch(repo, commit, path)
        except OSError as e:  # URLError, timeouts and refused connections are OSErrors
            _FAILED[repo] = (
                f"{repo}@{commit[:7]} could not be fetched ({e}); put a checkout at {path} (with a "
                f"{_MARKER} file holding the commit) or point NLGOALS_PINNED_DIR at a directory that has one"
            )
            pytest.skip(_FAILED[repo])
    if (path / _MARKER).read_text().strip() != commit:
        pytest.skip(f"{path}: {_MARKER} names another commit than {commit}")
    return path


def import_calvin() -> types.ModuleType:
    """CALVIN's ``calvin_agent.evaluation.evaluate_policy``, importable with its own
    ``calvin_env`` on the path. ``pyhash`` (unbuildable on current Pythons) is stood in for by our
    ``fnv1_32``, which is what CALVIN uses of it: the start layouts' seed."""
    calvin, calvin_env = checkout("mees/calvin"), checkout("mees/calvin_env")
    for p in (calvin / "calvin_models", calvin_env):
        if str(p) not in sys.path:
            sys.path.insert(0, str(p))
    if "pyhash" not in sys.modules:
        from nlgoals.eval.chains import fnv1_32

        pyhash = types.ModuleType("pyhash")
        pyhash.fnv1_32 = lambda: lambda text: fnv1_32(text.encode("utf-16-le"))
        sys.modules["pyhash"] = pyhash
    import calvin_agent.evaluation.evaluate_policy as evaluate_policy

    return evaluate_policy


def import_minari_checks() -> types.ModuleType:
    """Minari's own dataset checks (its ``tests/common.py``: ``check_data_integrity``,
    ``check_env_recovery``, ``check_episode_data_integrity``, ...)."""
    root = checkout("Farama-Foundation/Minari")
    spec = importlib.util.spec_from_file_location("minari_test_common", root / "tests" / "common.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def import_calvin_data_module():
    """A function building CALVIN's ``CalvinDataModule`` (from its own hydra config: ``vision_lang``
    datasets, the static camera, robot and scene state, absolute actions) on a dataset root, set
    up, with no image transforms. PyTorch Lightning 2 moved ``CombinedLoader`` out of
    ``pytorch_lightning.trainer.supporters``, which CALVIN imports it from; that module is stood in
    for by one holding Lightning's own class."""
    import_calvin()
    if "pytorch_lightning.trainer.supporters" not in sys.modules:
        from pytorch_lightning.utilities.combined_loader import CombinedLoader

        supporters = types.ModuleType("pytorch_lightning.trainer.supporters")
        supporters.CombinedLoader = CombinedLoader
        sys.modules["pytorch_lightning.trainer.supporters"] = supporters
    import calvin_agent
    import hydra
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    conf = Path(calvin_agent.__file__).parents[1] / "conf"

    def build(root):
        overrides = [
            "datamodule/datasets=vision_lang",
            "datamodule/observation_space=lang_rgb_static_robot_scene_abs_act",
            f"datamodule.root_data_dir={root}",
            "hydra/job_logging=default",
            "hydra/hydra_logging=default",
        ]
        with initialize_config_dir(config_dir=str(conf), version_base=None):
            cfg = compose("config", overrides=overrides)
        none = {"rgb_static": [], "robot_obs": [], "scene_obs": []}
        dm = hydra.utils.instantiate(cfg.datamodule, transforms=OmegaConf.create({"train": none, "val": none}))
        dm.prepare_data()
        dm.setup()
        return dm

    return build
