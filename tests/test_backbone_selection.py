"""Picking the backbone's pre-training epoch on held-out *training* pairs (issue 21: 30 epochs of
locked-text tuning over-fit the image tower; the evaluation's windows must not choose the epoch)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from nlgoals.backbones import load_backbone_file
from nlgoals.backbones.embedded import EmbeddedConfig
from nlgoals.checkpoint import read_checkpoint
from nlgoals.data.tabletop import PairBatches
from nlgoals.train.backbone import PretrainConfig, mean_pair_loss, pretrain_backbone

TEXTS = ["open the drawer", "close the drawer", "turn on the led", "turn off the led", "push the slider left"]


def _pairs(n: int = 40, seed: int = 0) -> tuple[np.ndarray, list[str]]:
    rng = np.random.default_rng(seed)
    texts = [TEXTS[i % len(TEXTS)] for i in range(n)]
    frames = rng.integers(0, 256, (n, 64, 64, 3), dtype=np.uint8)
    for i, t in enumerate(texts):  # a learnable cue: the task's own colour in a corner
        frames[i, :16, :16] = 40 * TEXTS.index(t)
    return frames, texts


def _train(tmp_path, **kw):
    frames, texts = _pairs()
    model = EmbeddedConfig(emb_dim=16, channels=4, words="tabletop")
    out = tmp_path / "backbone.pt"
    cfg = PretrainConfig(data="pairs", out=str(out), model=model, batch_size=8, lr=3e-3, **kw)
    pretrain_backbone(
        cfg, progress=False, train=PairBatches(frames, texts, 8, seed=0), val=PairBatches(frames, texts, 8, seed=None)
    )
    with open(out.with_suffix(".csv")) as f:
        rows = list(csv.DictReader(f))
    return cfg, out, rows


def test_split_sets_aside_a_seeded_share_of_the_pairs_disjointly():
    frames, texts = _pairs(40)
    fit, held = PairBatches(frames, texts, 8, seed=0).split(0.25, seed=3)
    assert (len(fit.texts), len(held.texts)) == (30, 10)
    seen = {bytes(f.numpy()) for f in fit.frames} | {bytes(f.numpy()) for f in held.frames}
    assert len(seen) == 40  # every pair in exactly one part (the frames are all distinct)
    again = PairBatches(frames, texts, 8, seed=0).split(0.25, seed=3)[1]
    assert torch.equal(again.frames, held.frames)
    other = PairBatches(frames, texts, 8, seed=0).split(0.25, seed=4)[1]
    assert not torch.equal(other.frames, held.frames)
    assert held.rng is None and [b["text"] for b in held] == [b["text"] for b in held]  # fixed order


def test_the_saved_weights_are_the_epoch_with_the_lowest_held_out_loss(tmp_path):
    cfg, out, rows = _train(tmp_path, epochs=8, holdout=0.25)
    assert len(rows) == 8
    losses = [float(r["holdout_loss"]) for r in rows]
    best = int(np.argmin(losses))
    assert best < 7  # the held-out loss rose at the end here, so the saved weights are not the last's
    assert read_checkpoint(out, "backbone file", "kind")["trained_on"]["selected_epoch"] == best
    frames, texts = _pairs()
    held = PairBatches(frames, texts, 8, seed=0).split(cfg.holdout, cfg.seed)[1]
    backbone = load_backbone_file(out)
    assert mean_pair_loss(backbone, held) == pytest.approx(losses[best], rel=1e-5)


def test_patience_stops_at_the_first_run_of_epochs_without_a_better_held_out_loss(tmp_path):
    _, _, rows = _train(tmp_path, epochs=12, holdout=0.25, patience=2)
    losses = [float(r["holdout_loss"]) for r in rows]
    best_so_far = [int(np.argmin(losses[: k + 1])) for k in range(len(losses))]
    for k in range(len(losses) - 1):
        assert k - best_so_far[k] < 2, f"should have stopped after epoch {k}"
    last = len(losses) - 1
    assert last == 11 or last - best_so_far[last] == 2


def test_without_a_holdout_every_epoch_runs_and_the_log_has_no_held_out_loss(tmp_path):
    _, out, rows = _train(tmp_path, epochs=3)
    assert len(rows) == 3 and all(r["holdout_loss"] == "nan" for r in rows)
    assert "selected_epoch" not in read_checkpoint(out, "backbone file", "kind")["trained_on"]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"holdout": 1.0}, "holdout must be in"),
        ({"holdout": -0.1}, "holdout must be in"),
        ({"patience": 2}, "patience"),
    ],
)
def test_bad_selection_settings_are_refused_naming_the_field(tmp_path, kw, match):
    with pytest.raises(ValueError, match=match):
        _train(tmp_path, epochs=1, **kw)


def test_a_held_out_share_too_small_for_one_batch_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"raise backbone\.pretrain\.holdout"):
        _train(tmp_path, epochs=1, holdout=0.02)
