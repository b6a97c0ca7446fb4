"""The behaviour-cloning loop: RCBC learns on a tiny dataset, checkpoints hold everything needed to
reload the policy, and an interrupted run resumes to the same weights as an uninterrupted one."""

from __future__ import annotations

import csv
import dataclasses
import os

import numpy as np
import pytest
import torch

import nlgoals_rs
from nlgoals.models import PolicyConfig
from nlgoals.train.babyai import CBCTrainConfig, chunk_sequences, load_checkpoint, rcbc_batch, train_cbc


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("train") / "ds"
    nlgoals_rs.gen_dataset_main(
        [
            "--preset",
            "babyai-small",
            "--episodes",
            "256",
            "--val-episodes",
            "0",
            "--shards",
            "1",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    return str(out)


def config(data, out, **kw):
    policy = PolicyConfig(spec_dim=0, hidden_dim=32, perception_dim=16)
    return CBCTrainConfig(
        data=data, out=str(out), policy=policy, tile_size=5, batch_size=32, lr=3e-3, log_every=4, **kw
    )


def test_rcbc_batches_drop_the_post_success_step_and_condition_on_reward_and_task(data):
    ds = nlgoals_rs.Dataset(data)
    from nlgoals.data import EpisodeDataset

    batch = EpisodeDataset(data, tile_size=5, convention="states").__getitems__([0, 1, 2])
    frames, proprio, spec, lens, actions = rcbc_batch(batch, 6)
    for i in range(3):
        ep = ds[i]
        k = len(ep["actions"])
        assert lens[i] == k and actions[i, :k].tolist() == list(ep["actions"])
        assert spec[i].nonzero().flatten().tolist() == [ep["task"]]
        assert spec[i, ep["task"]].item() == pytest.approx(float(ep["rewards"][-1]))
    # Frames stay uint8: the policy normalises the real ones after dropping padding.
    assert frames.dtype == torch.uint8 and frames.shape[2] == 3 and proprio.shape[-1] == 1


def test_rcbc_learns_and_its_checkpoint_reloads(data, tmp_path):
    path = train_cbc(config(data, tmp_path / "run", epochs=4), progress=False)
    policy, cfg, ckpt = load_checkpoint(path)
    assert cfg.policy.spec_dim == 6 and ckpt["epoch"] == 4
    with open(tmp_path / "run" / "log.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows, "the log has rows"
    losses = [float(r["loss"]) for r in rows]
    assert losses[-1] < 0.8 * losses[0], losses
    assert float(rows[-1]["action_acc"]) > float(rows[0]["action_acc"])
    # Reloaded weights act exactly as the saved ones.
    policy.eval()
    x = torch.randn(1, 3, 40, 40)
    policy.reset()
    a = policy.step(x, torch.zeros(1, 1), torch.zeros(1, 6))
    again, _, _ = load_checkpoint(path)
    again.eval()
    assert torch.equal(a, again.step(x, torch.zeros(1, 1), torch.zeros(1, 6)))


def test_chunks_keep_every_real_step_once_in_order_and_never_pad(data):
    from nlgoals.data import EpisodeDataset

    batch = EpisodeDataset(data, tile_size=5, convention="states").__getitems__(list(range(16)))
    frames, proprio, spec, lens, actions = rcbc_batch(batch, 6)
    rng = np.random.default_rng(3)
    f, p, s, n, a, rows, starts = chunk_sequences(frames, proprio, spec, lens, actions, 4, rng)
    assert f.shape[1] == 4 and n.max() <= 4 and n.min() >= 1 and int(n.sum()) == int(lens.sum())
    # Each piece says where it came from: its sequence and its first step there.
    for k in range(len(n)):
        assert torch.equal(f[k, : n[k]], frames[rows[k], starts[k] : starts[k] + n[k]])
    # Concatenating each episode's pieces gives back its real steps, in order, with its own spec.
    k = 0
    firsts = []
    for b in range(16):
        got_a, got_f, got_p = [], [], []
        firsts.append(int(n[k]))
        while len(got_a) < lens[b]:
            assert torch.equal(s[k], spec[b])
            got_a += a[k, : n[k]].tolist()
            got_f.append(f[k, : n[k]])
            got_p.append(p[k, : n[k]])
            k += 1
        assert got_a == actions[b, : lens[b]].tolist()
        assert torch.equal(torch.cat(got_f), frames[b, : lens[b]])
        assert torch.equal(torch.cat(got_p), proprio[b, : lens[b]])
    assert k == len(n)
    assert len(set(firsts)) > 1, "the first piece's length (the phase) is drawn per episode"
    with pytest.raises(ValueError, match="train_chunk"):
        train_cbc(config(data, "/nonexistent", train_chunk=-1), progress=False)


def test_chunked_training_learns(data, tmp_path):
    train_cbc(config(data, tmp_path / "chunked", epochs=3, train_chunk=5), progress=False)
    with open(tmp_path / "chunked" / "log.csv") as f:
        losses = [float(r["loss"]) for r in csv.DictReader(f)]
    assert losses[-1] < 0.8 * losses[0], losses


def test_an_interrupted_run_resumes_to_the_same_weights(data, tmp_path):
    whole = train_cbc(config(data, tmp_path / "whole", epochs=2), progress=False)
    part = config(data, tmp_path / "part", epochs=2)
    train_cbc(dataclasses.replace(part, epochs=1), progress=False)  # "killed" after one epoch
    with pytest.raises(ValueError, match="another configuration"):
        train_cbc(part, progress=False)  # epochs differ from the saved run's: refused
    ckpt = torch.load(tmp_path / "part" / "checkpoint.pt", weights_only=True)
    ckpt["config"]["epochs"] = 2  # the same run, asked to go on to 2 epochs
    torch.save(ckpt, tmp_path / "part" / "checkpoint.pt")
    resumed = train_cbc(part, progress=False)
    a, b = torch.load(whole, weights_only=True), torch.load(resumed, weights_only=True)
    assert a["step"] == b["step"]
    for k, v in a["policy"].items():
        assert torch.equal(v, b["policy"][k]), k


def test_tensorboard_events_are_written(data, tmp_path):
    train_cbc(config(data, tmp_path / "tb", epochs=1), progress=False)
    assert list((tmp_path / "tb" / "tb").glob("events.out.tfevents.*"))


def test_ddp_with_two_gloo_processes_splits_each_epoch(data, tmp_path):
    import sys

    from bounded import run_bounded

    out = tmp_path / "ddp"
    # --standalone: torchrun picks its own free rendezvous port (no race with another test's port).
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    cmd += ["-m", "nlgoals", "train-policy", "--data", data, "--out", str(out), "--epochs", "1"]
    cmd += ["--batch-size", "16", "--hidden", "16", "--tile-size", "5", "--precision", "fp32"]
    run = run_bounded(cmd, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert run.returncode == 0, run.stderr[-3000:]
    policy, _, ckpt = load_checkpoint(out / "checkpoint.pt")
    assert ckpt["world_size"] == 2
    # 256 episodes, half per rank, 16 per step: each rank took 8 steps, one epoch.
    assert ckpt["step"] == 256 // 2 // 16 and ckpt["epoch"] == 1
    assert all(torch.isfinite(p).all() for p in policy.parameters())


def test_cosine_schedule_decays_to_zero_and_resumes_exactly(data, tmp_path, monkeypatch):
    from nlgoals.train.loop import lr_factor

    f = lr_factor("cosine", 10)
    assert (f(0), f(5), f(10), f(20)) == (1.0, pytest.approx(0.5), pytest.approx(0.0), pytest.approx(0.0))
    with pytest.raises(ValueError, match="lr_schedule"):
        lr_factor("step", 10)
    whole = train_cbc(config(data, tmp_path / "whole", epochs=2, lr_schedule="cosine"), progress=False)
    part = config(data, tmp_path / "part", epochs=2, lr_schedule="cosine")
    real_save, saves = torch.save, []

    def killed_at_second_save(*args, **kwargs):  # the process dies while saving epoch 2
        saves.append(1)
        if len(saves) == 2:
            raise KeyboardInterrupt
        return real_save(*args, **kwargs)

    monkeypatch.setattr(torch, "save", killed_at_second_save)
    with pytest.raises(KeyboardInterrupt):
        train_cbc(part, progress=False)
    monkeypatch.setattr(torch, "save", real_save)
    a, b = torch.load(whole, weights_only=True), torch.load(train_cbc(part, progress=False), weights_only=True)
    assert a["step"] == b["step"] and b["scheduler"]["last_epoch"] == b["step"]
    for k, v in a["policy"].items():
        assert torch.equal(v, b["policy"][k]), k
