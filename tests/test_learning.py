"""Backbones, CLIPT training and checks, GCBC conditioning, the GMG experiment's configs and its
whole tiny pipeline (the evaluation itself is tested in ``test_gmg_eval.py``). Bot goal frames must
equal the env's own renders of the solved state."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

import nlgoals_rs
from nlgoals.backbones import load_backbone
from nlgoals.backbones.embedded import VOCAB, EmbeddedBackbone, EmbeddedConfig, tokenize
from nlgoals.config import from_dict
from nlgoals.eval.clipt import top_k_accuracy
from nlgoals.eval.confound import KEY, RED
from nlgoals.eval.gmg import GMGEvalConfig, bot_goals
from nlgoals.experiments.gmg import GMGExperiment, load_experiment
from nlgoals.features import Features
from nlgoals.models.clipt import CLIPT, CLIPTConfig
from nlgoals.train.clipt import CLIPTTrainConfig, load_clipt, train_clipt

TINY_OPENCLIP = {
    "embed_dim": 16,
    "vision_cfg": {"image_size": 32, "layers": 1, "width": 32, "patch_size": 8, "head_width": 16},
    "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 32, "heads": 2, "layers": 1},
}


def test_tokenizer_lowercases_splits_punctuation_and_maps_unknown_words():
    ids, lens = tokenize(["Go to the RED ball, then open a door", "xyzzy"])
    assert lens.tolist() == [9, 1]
    words = [VOCAB[i] for i in ids[0, :9].tolist()]
    assert words == ["go", "to", "the", "red", "ball", "then", "open", "a", "door"]
    assert ids[1, 0] == 1 and (ids[1, 1:] == 0).all()  # <unk>, then padding


def test_embedded_backbone_round_trips_through_its_reference_and_detects_corruption():
    torch.manual_seed(0)
    model = EmbeddedBackbone(EmbeddedConfig(emb_dim=16)).eval()
    frames = torch.randint(0, 256, (3, 3, 64, 64), dtype=torch.uint8)
    ref = model.reference()
    again = load_backbone(ref)
    with torch.no_grad():
        assert torch.equal(model.encode_images(frames), again.encode_images(frames))
        assert torch.equal(model.encode_text(["go to the key"]), again.encode_text(["go to the key"]))
        # Other resolutions are resized to the backbone's own; other statistics change the result.
        assert model.encode_images(torch.zeros(2, 3, 96, 96, dtype=torch.uint8)).shape == (2, 16)
        assert not torch.equal(model.encode_images(frames, stats="half"), model.encode_images(frames))
    assert not any(p.requires_grad for p in again.parameters())
    bad = dict(ref, state=ref["state"][:-1] + bytes([ref["state"][-1] ^ 1]))
    with pytest.raises(ValueError, match="sha256"):
        load_backbone(bad)
    with pytest.raises(ValueError, match="kind"):
        load_backbone({"kind": "clip-from-the-internet"})


def test_openclip_backbone_builds_offline_and_round_trips(tmp_path):
    open_clip = pytest.importorskip("open_clip")
    from nlgoals.backbones.openclip import OpenCLIPBackbone

    model = OpenCLIPBackbone("nlgoals-test-tiny", None, model_config=TINY_OPENCLIP, seed=3)
    assert model.emb_dim == 16 and model.image_size == 32
    frames = torch.randint(0, 256, (2, 3, 64, 64), dtype=torch.uint8)
    with torch.no_grad():
        img, txt = model.encode_images(frames), model.encode_text(["go to the red ball", "open the door"])
    assert img.shape == (2, 16) and txt.shape == (2, 16)
    # The reference rebuilds the same weights (seeded random init) ...
    again = load_backbone(model.reference())
    with torch.no_grad():
        assert torch.equal(again.encode_images(frames), img)
    # ... and a local checkpoint file loads through open_clip's own loader.
    path = tmp_path / "weights.pt"
    torch.save(model.model.state_dict(), path)
    from_file = OpenCLIPBackbone("nlgoals-test-tiny", str(path), model_config=TINY_OPENCLIP)
    with torch.no_grad():
        assert torch.allclose(from_file.encode_text(["go to the red ball", "open the door"]), txt)
    with pytest.raises(ValueError, match="neither a local file nor a known tag"):
        OpenCLIPBackbone("nlgoals-test-tiny", str(tmp_path / "missing.pt"), model_config=TINY_OPENCLIP)
    with pytest.raises(ValueError, match="unknown OpenCLIP model"):
        OpenCLIPBackbone("no-such-model", None)
    assert "ViT-L-14" in open_clip.list_models()


def test_top_k_counts_ties_against_the_true_pair():
    assert top_k_accuracy(np.eye(4), ks=(1,)) == {1: 1.0}
    assert top_k_accuracy(np.ones((4, 4)), ks=(1, 4)) == {1: 0.0, 4: 1.0}
    sim = np.array([[0.1, 0.9, 0.0], [0.0, 1.0, 0.5], [0.3, 0.2, 0.1]])
    assert top_k_accuracy(sim, ks=(1, 2, 3)) == {1: 1 / 3, 2: 2 / 3, 3: 1.0}


def test_clipt_masks_zero_the_named_inputs():
    torch.manual_seed(0)
    m = CLIPT(CLIPTConfig(emb_dim=8, contextualize_text=True))
    s, e, t = torch.randn(3, 2, 8)
    m.set_mask("vis_end")
    assert torch.equal(m.visual(s, e), m.visual(s, torch.randn(2, 8)))
    m.set_mask("second_half")
    assert torch.equal(m.textual(t, s), m.textual(torch.randn(2, 8), s))
    assert not torch.equal(m.textual(t, s), m.textual(t, torch.randn(2, 8)))
    m.set_mask("txt_context")
    assert torch.equal(m.textual(t, s), m.textual(t, torch.randn(2, 8)))
    with pytest.raises(ValueError, match="mask must be one of"):
        m.set_mask("everything")


def _synthetic_features(n=1200, u=16, seed=0) -> Features:
    """Texts that are a fixed function of the end frame: learnable by MLP_vis."""
    rng = np.random.default_rng(seed)
    start = rng.normal(size=(n, u)).astype(np.float32)
    end = rng.normal(size=(n, u)).astype(np.float32)
    text = (end @ rng.normal(size=(u, u))).astype(np.float32)
    split = (np.arange(n) >= n - 300).astype(np.uint8)
    return Features(
        {
            "start": start,
            "end": end,
            "text": text,
            "task": np.zeros(n, np.int64),
            "split": split,
            "frame_size": 64,
            "digest": "synthetic",
        }
    )


def test_clipt_phases_learn_freeze_and_are_reused(tmp_path):
    feats = _synthetic_features()
    ref = {"kind": "synthetic"}
    common = dict(lr=3e-3, batch_size=50, max_epochs=12, patience=3, train_subset=None)
    p1 = train_clipt(CLIPTTrainConfig(out=str(tmp_path / "1p"), phase="1p", **common), feats, ref, progress=False)
    m1, ck1 = load_clipt(p1)
    hist = ck1["history"]
    assert hist[ck1["best_epoch"]]["val_loss"] < hist[0]["val_loss"] - 0.3, hist
    assert ck1["best_val_loss"] == min(h["val_loss"] for h in hist)  # the best epoch is kept
    assert m1.textual_head is None
    p2 = train_clipt(
        CLIPTTrainConfig(out=str(tmp_path / "2p"), phase="2p", init=str(p1), **common), feats, ref, progress=False
    )
    m2, _ = load_clipt(p2)
    for a, b in zip(m1.visual_head.parameters(), m2.visual_head.parameters(), strict=True):
        assert torch.equal(a, b)  # frozen in phase 2
    assert m2.textual_head is not None
    mtime = p2.stat().st_mtime_ns
    again = train_clipt(
        CLIPTTrainConfig(out=str(tmp_path / "2p"), phase="2p", init=str(p1), **common), feats, ref, progress=False
    )
    assert again.stat().st_mtime_ns == mtime  # a finished identical run is reused
    with pytest.raises(ValueError, match="needs init"):
        train_clipt(CLIPTTrainConfig(out=str(tmp_path / "x"), phase="2p"), feats, ref, progress=False)
    with pytest.raises(ValueError, match="not a phase-1"):
        train_clipt(CLIPTTrainConfig(out=str(tmp_path / "y"), phase="2p", init=str(p2)), feats, ref, progress=False)
    # The alignment term pulls each textual embedding onto its own trajectory's visual one.
    aligned = train_clipt(
        CLIPTTrainConfig(out=str(tmp_path / "2pa"), phase="2p", init=str(p1), align=10.0, **common),
        feats,
        ref,
        progress=False,
    )
    ma, _ = load_clipt(aligned)
    held = feats.ids("val")
    start, end, text = (feats.torch(k, held) for k in ("start", "end", "text"))

    def cos(m):
        with torch.no_grad():
            return torch.nn.functional.cosine_similarity(m.textual(text, start), m.visual(start, end)).mean()

    assert cos(ma) > cos(m2) + 0.05 and cos(ma) > 0.8
    with pytest.raises(ValueError, match="phase 2p only"):
        train_clipt(CLIPTTrainConfig(out=str(tmp_path / "z"), phase="1p", align=1.0), feats, ref, progress=False)


@pytest.mark.parametrize("confounded", [True, False])
def test_bot_goal_frames_are_the_solved_states(confounded):
    cfg = GMGEvalConfig(confounded=confounded, num_rollouts=12, start_seed=500)
    seeds, frames, missions = bot_goals(cfg, tile_size=8)
    assert frames.shape == (12, 64, 64, 3) and set(missions) == {"go to the key"}
    for seed, frame in zip(seeds, frames, strict=True):
        env = nlgoals_rs.make(cfg.level, seed=seed, confound=[("key", "red")], decorrelate=not confounded)
        sol = env.solve()
        assert sol["success"]
        env = nlgoals_rs.make(cfg.level, seed=seed, confound=[("key", "red")], decorrelate=not confounded)
        for a in sol["actions"]:
            env.step(int(a))
        np.testing.assert_array_equal(frame, env.render(tile_size=8, highlight=False))
        grid = env.full_encoding()
        keys = grid[(grid[..., 0] == KEY)]
        reds = grid[(grid[..., 1] == RED) & np.isin(grid[..., 0], (5, 6, 7))]
        if confounded:
            assert (keys[:, 1] == RED).all()
        else:
            assert (keys[:, 1] != RED).all() and len(reds) >= 1


def test_experiment_configs_load_and_reject_unknown_fields(tmp_path):
    for scale in ("tiny", "small", "paper"):
        exp = load_experiment(scale)
        assert exp.scale == scale and len(exp.seeds) >= 2
    paper = load_experiment("paper")
    assert (paper.train.policy.hidden_dim, paper.train.tile_size, paper.backbone.kind) == (2048, 28, "openclip")
    assert (paper.eval.max_steps, paper.eval.reset_every, paper.eval.num_rollouts) == (100, 7, 1000)
    assert paper.backbone.frame_size == 224 and load_experiment("tiny").backbone.frame_size == 64
    compat = load_experiment("small", overrides={"reference_compat": True})
    assert (compat.eval.max_steps, compat.eval.reset_every, compat.rcbc_lr) == (50, 6, 5e-4)
    assert (compat.eval.eval_stats, compat.eval.actions, compat.train.policy.encoder) == ("half", "argmax", "thesis")
    assert (compat.clipt.clipt.exp_temperature, compat.clipt.clipt.text_first) == (False, True)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"train": {"policy": {"hiden_dim": 3}}}))
    with pytest.raises(ValueError, match=r"train\.policy: unknown field\(s\) \['hiden_dim'\]"):
        load_experiment("tiny", str(bad))
    bad.write_text("{ nope")
    with pytest.raises(ValueError, match=r"bad\.json: invalid JSON"):
        load_experiment("tiny", str(bad))
    with pytest.raises(ValueError, match="scale must be one of"):
        load_experiment("huge")
    with pytest.raises(ValueError, match="unknown field"):
        from_dict(GMGExperiment, {"nope": 1})


def test_a_partial_nested_config_keeps_its_fields_default_not_its_classes():
    # GMGExperiment.train defaults to the thesis' policy (tile 28, lr 5e-5, GRU 2048), which differs
    # from CBCHyperparams' own defaults: setting one field must not reset the others to the class's.
    exp = from_dict(GMGExperiment, {"train": {"epochs": 2, "policy": {"film": True}}})
    assert (exp.train.epochs, exp.train.tile_size, exp.train.lr) == (2, 28, 5e-5)
    assert (exp.train.policy.hidden_dim, exp.train.policy.film, exp.train.policy.spec_dim) == (2048, True, 0)
    from nlgoals.experiments.tabletop import TabletopExperiment

    partial = {"backbone": {"pretrain": {"epochs": 1}}, "train": {"policy": {"hidden_dim": 8}}}
    tab = from_dict(TabletopExperiment, partial)
    assert (tab.backbone.pretrain.model.words, tab.backbone.pretrain.epochs) == ("tabletop", 1)
    assert (tab.train.policy.actor, tab.train.policy.hidden_dim, tab.clipt.train_subset) == ("dlml", 8, None)


def test_experiment_stages_build_their_run_configs_from_the_embedded_ones():
    from nlgoals.config import extend
    from nlgoals.experiments.gmg import make_suite

    exp = load_experiment("tiny")
    suite = make_suite(exp, ["Custom-GoToObjK-v0"])
    env = {"confounded": False, "level": "Custom-GoToObjK-v0", "confound": (("key", "red"),)}
    assert dataclasses.asdict(suite.base) == dataclasses.asdict(exp.eval) | env
    run = extend(CLIPTTrainConfig, exp.clipt, out="x", phase="2p")
    assert (run.lr, run.align, run.train_subset, run.phase) == (exp.clipt.lr, 10.0, 2000, "2p")
    with pytest.raises(TypeError, match="does not extend"):
        extend(GMGEvalConfig, exp.clipt)


def test_clipt_validation_loss_counts_a_split_smaller_than_a_batch(tmp_path):
    feats = _synthetic_features(n=400)
    cfg = CLIPTTrainConfig(out=str(tmp_path), phase="1p", batch_size=64, max_epochs=2, train_subset=300)
    _, ck = load_clipt(train_clipt(cfg, feats, {"kind": "synthetic"}, progress=False))
    assert all(h["val_loss"] > 0.5 for h in ck["history"])  # 30 validation episodes, not a silent 0


def test_checkpoint_readers_name_the_file(tmp_path):
    from nlgoals.backbones import load_backbone_file
    from nlgoals.train.babyai import load_checkpoint

    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match=r"junk\.pt is not a readable policy checkpoint"):
        load_checkpoint(junk)
    with pytest.raises(FileNotFoundError, match=r"CLIPT checkpoint .*missing\.pt does not exist"):
        load_clipt(tmp_path / "missing.pt")
    torch.save({"policy": 1}, tmp_path / "p.pt")
    with pytest.raises(ValueError, match="is not a backbone file \\(no 'kind' field\\)"):
        load_backbone_file(tmp_path / "p.pt")
