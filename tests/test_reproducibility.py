"""The embedded backbone's pre-training, its features and CLIPT give the same bits in fresh
processes, whatever the caller's thread count (``nlgoals.reproducibility``)."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

import nlgoals_rs

# One run: pre-train the backbone, cache its features, train CLIPT 1P then 2P on them.
_RUN = """
import sys, torch
data, out, threads = sys.argv[1], sys.argv[2], int(sys.argv[3])
torch.set_num_threads(threads)
from nlgoals.backbones import load_backbone_file
from nlgoals.backbones.embedded import EmbeddedConfig
from nlgoals.train.backbone import PretrainConfig, pretrain_backbone
from nlgoals.data import cached_features
from nlgoals.train.clipt import CLIPTTrainConfig, train_clipt
model = EmbeddedConfig(emb_dim=32, channels=16, word_dim=16, text_hidden=32)
path = pretrain_backbone(PretrainConfig(data=data, out=f"{out}/backbone.pt", model=model, batch_size=64, epochs=2),
                         progress=False)
backbone = load_backbone_file(path)
feats = cached_features(backbone, data, f"{out}/features", progress=False)
ref = backbone.reference()
common = dict(batch_size=32, max_epochs=2, patience=2, train_subset=None)
p1 = train_clipt(CLIPTTrainConfig(out=f"{out}/1p", phase="1p", **common), feats, ref, progress=False)
train_clipt(CLIPTTrainConfig(out=f"{out}/2p", phase="2p", init=str(p1), **common), feats, ref, progress=False)
assert torch.get_num_threads() == threads  # the caller's count is restored
"""


def _outputs(out) -> dict[str, np.ndarray]:
    """Every trained weight and every feature of one run, by name."""
    ref = torch.load(out / "backbone.pt", map_location="cpu", weights_only=True)
    arrays = {f"backbone.{k}": v.numpy() for k, v in torch.load(io.BytesIO(ref["state"]), weights_only=True).items()}
    for phase in ("1p", "2p"):
        ckpt = torch.load(out / phase / "clipt.pt", map_location="cpu", weights_only=True)
        arrays |= {f"clipt{phase}.{k}": v.numpy() for k, v in ckpt["clipt"].items()}
    (cache,) = (out / "features").glob("*.npz")
    with np.load(cache) as z:
        arrays |= {f"features.{k}": z[k] for k in ("start", "end", "text")}
    return arrays


def test_backbone_features_and_clipt_are_bit_identical_across_processes_and_thread_counts(tmp_path):
    data = tmp_path / "play"
    nlgoals_rs.gen_dataset_main(
        ["--preset", "babyai-play", "--episodes", "640", "--val-episodes", "64", "--seed", "0", "--out", str(data)]
    )
    # The runs set MKL's mode themselves (nlgoals' import does), as a user's fresh process would.
    env = {k: v for k, v in os.environ.items() if k != "MKL_CBWR"}
    runs = {}
    # Unpinned, 1 and 3 threads differ in MKL's small GEMMs and in oneDNN's convolution weight gradient.
    for threads in (1, 3):
        out = tmp_path / f"run-{threads}"
        subprocess.run(
            [sys.executable, "-c", _RUN, str(data), str(out), str(threads)], check=True, env=env, timeout=600
        )
        runs[threads] = _outputs(out)
    a, b = runs[1], runs[3]
    assert a.keys() == b.keys()
    differ = [k for k in a if a[k].dtype != b[k].dtype or a[k].shape != b[k].shape or a[k].tobytes() != b[k].tobytes()]
    assert not differ, f"not bit-identical between 1 and 3 threads: {differ}"


def test_pinned_threads_restores_the_callers_count():
    from nlgoals.reproducibility import pinned_threads

    before = torch.get_num_threads()
    with pinned_threads(before + 1):
        assert torch.get_num_threads() == before + 1
    with pinned_threads(None):
        assert torch.get_num_threads() == before
    with pytest.raises(KeyError), pinned_threads(before + 1):
        raise KeyError
    assert torch.get_num_threads() == before
