"""Checkpoints load without running code: a planted malicious pickle is refused by every reader,
an old checkpoint (with pickled NumPy objects) is refused with the way out named, and the one-shot
converter makes it load safely only when told the file is trusted."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from nlgoals.checkpoint import (
    UnsafeCheckpointError,
    convert_checkpoint,
    generator_state,
    read_checkpoint,
    restore_generator,
    save_checkpoint,
)


class Planted:
    """Unpickling this creates a file: the side effect a malicious checkpoint would have."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _plant(path, marker, kind):
    torch.save({"kind": kind, "config": {}, "payload": Planted(marker)}, path)


@pytest.mark.parametrize("kind", ["clipt", "gcbc-babyai", "gcbc-tabletop", "embedded"])
def test_a_planted_pickle_is_refused_by_every_reader_and_never_runs(tmp_path, kind):
    from nlgoals.backbones import load_backbone_file
    from nlgoals.train.babyai import load_checkpoint
    from nlgoals.train.clipt import load_clipt
    from nlgoals.train.tabletop import load_tabletop_policy

    marker = tmp_path / "pwned"
    path = tmp_path / "shared.pt"
    _plant(path, marker, kind)
    for reader in (load_clipt, load_checkpoint, load_tabletop_policy, load_backbone_file):
        with pytest.raises(UnsafeCheckpointError, match=r"shared\.pt holds Python objects that a safe load refuses"):
            reader(path)
    assert not marker.exists()
    # The converter runs the pickle only when told the file is trusted.
    with pytest.raises(UnsafeCheckpointError, match="only for a file whose origin you trust"):
        convert_checkpoint(path)
    assert not marker.exists()


def test_an_old_checkpoint_is_refused_then_converted_once_and_its_generator_kept(tmp_path):
    rng = np.random.default_rng(5)
    rng.random(3)
    old = {"kind": "gcbc-babyai", "coin_rng": rng, "stats": np.arange(4.0), "epoch": np.int64(2)}
    path = tmp_path / "old.pt"
    torch.save(old, path)
    with pytest.raises(UnsafeCheckpointError, match=r"nlgoals convert-checkpoint --trust .*old\.pt"):
        read_checkpoint(path, "policy checkpoint", "kind")
    out = convert_checkpoint(path, tmp_path / "new.pt", trust=True)
    data = read_checkpoint(out, "policy checkpoint", "kind")
    assert data["epoch"] == 2 and torch.equal(data["stats"], torch.arange(4.0, dtype=torch.float64))
    assert np.array_equal(restore_generator(data["coin_rng"]).random(5), rng.random(5))


def test_generator_state_round_trips_through_a_safe_checkpoint(tmp_path):
    rng = np.random.default_rng(11)
    rng.integers(0, 9, 7)
    save_checkpoint({"kind": "x", "rng": generator_state(rng)}, tmp_path / "c.pt")
    back = restore_generator(read_checkpoint(tmp_path / "c.pt", "checkpoint", "kind")["rng"])
    assert np.array_equal(back.integers(0, 1000, 20), rng.integers(0, 1000, 20))
    with pytest.raises(ValueError, match="unknown NumPy bit generator 'os'"):
        restore_generator({"bit_generator": "os", "state": {}})


def test_convert_checkpoint_command_needs_trust(tmp_path):
    path = tmp_path / "old.pt"
    torch.save({"kind": "clipt", "rng": np.random.default_rng(0)}, path)
    cmd = [sys.executable, "-m", "nlgoals", "convert-checkpoint", str(path)]
    refused = subprocess.run(cmd, capture_output=True, text=True, env=os.environ)
    assert refused.returncode == 2 and "--trust" in refused.stdout
    done = subprocess.run([*cmd, "--trust"], capture_output=True, text=True, env=os.environ)
    assert done.returncode == 0, done.stderr
    assert read_checkpoint(path, "CLIPT checkpoint", "kind")["rng"]["bit_generator"] == "PCG64"
