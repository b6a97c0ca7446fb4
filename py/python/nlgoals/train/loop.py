"""What every policy training loop shares: the learning-rate schedule, bf16 autocast, the CSV +
TensorBoard log that a resumed run appends to, and checkpoints tagged with their kind and config
that are checked before a run resumes from them.

The loops themselves (``nlgoals.train.babyai``, ``nlgoals.train.tabletop``) differ in what a batch
is and what they validate; everything here is what they would otherwise both repeat."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

import torch

from nlgoals.checkpoint import read_kind, save_checkpoint

SCHEDULES = ("constant", "cosine")
PRECISIONS = ("fp32", "bf16", "auto")


@dataclasses.dataclass
class LoopHyperparams:
    """What every policy loop is configured by (each world's hyperparameters extend it)."""

    epochs: int = 10
    #: "constant" (the thesis) or "cosine" decay to zero over the run.
    lr_schedule: str = "constant"
    #: Stop after this many optimiser steps (None: full epochs).
    max_steps: int | None = None
    #: Optimiser steps between training rows of the CSV log.
    log_every: int = 50
    #: TensorBoard event files in ``out/tb`` (beside the CSV log).
    tensorboard: bool = True
    #: "fp32", "bf16" (CPU autocast; about 2x faster at 96-128 px on CPUs with AVX512-BF16 or
    #: AMX) or "auto" (bf16 where the CPU has it).
    precision: str = "auto"


def lr_factor(schedule: str, total_steps: int):
    """The learning-rate multiplier per optimiser step: "constant" (the thesis) or "cosine"
    (half a cosine from 1 down to 0 over the run)."""
    if schedule == "constant":
        return lambda step: 1.0
    if schedule == "cosine":
        return lambda step: 0.5 * (1.0 + math.cos(math.pi * min(step, total_steps) / total_steps))
    raise ValueError(f"lr_schedule must be 'constant' or 'cosine', got {schedule!r}")


def scheduler(optimiser: torch.optim.Optimizer, schedule: str, total_steps: int) -> torch.optim.lr_scheduler.LambdaLR:
    """``schedule``'s ``LambdaLR`` over ``total_steps`` optimiser steps (at least one)."""
    return torch.optim.lr_scheduler.LambdaLR(optimiser, lr_factor(schedule, max(total_steps, 1)))


def use_bf16(precision: str, device: torch.device | None = None) -> bool:
    """Whether ``precision`` means bf16 autocast: on the CPU "auto" is bf16 where it has
    AVX512-BF16 or AMX; on a GPU anything but "fp32" is."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be 'fp32', 'bf16' or 'auto', got {precision!r}")
    if device is not None and device.type != "cpu":
        return precision != "fp32"
    if precision == "auto":
        return bool(getattr(torch.backends.mkldnn, "is_available", lambda: False)()) and bool(
            torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
        )
    return precision == "bf16"


def autocast(device: torch.device | str, bf16: bool):
    """The forward pass's autocast context (a no-op unless ``bf16``)."""
    device_type = device if isinstance(device, str) else device.type
    return torch.autocast(device_type, dtype=torch.bfloat16, enabled=bf16)


def float_outputs(out):
    """The actor's outputs (a tensor or a tuple of them) in float32, as the losses expect them
    after a bf16 forward pass."""
    return out.float() if isinstance(out, torch.Tensor) else tuple(t.float() for t in out)


def optimiser_step(policy, optimiser, schedule, out, actions: torch.Tensor, lens: torch.Tensor) -> float:
    """One optimiser and schedule step on the policy's loss of ``out`` against ``actions``;
    returns the loss."""
    loss = policy.loss(out, actions, lens)
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    optimiser.step()
    schedule.step()
    return loss.item()


def finished(config, epoch: int, step: int) -> bool:
    """Whether a run of ``config`` (``epochs``, ``max_steps``) is done at ``epoch``/``step``."""
    return epoch >= config.epochs or (config.max_steps is not None and step >= config.max_steps)


def save_run_checkpoint(path: Path, kind: str, config, **state) -> None:
    """The run's checkpoint: its ``kind``, its full ``config`` (a dataclass) and ``state``, written
    atomically (never a half-written checkpoint)."""
    save_checkpoint({"kind": kind, "config": dataclasses.asdict(config), **state}, path)


def resumable_checkpoint(path: Path, kind: str, config, what: str, clipt_sha256: str | None) -> dict | None:
    """The checkpoint at ``path`` to resume from (None when there is none), after checking it is
    this ``kind``, this configuration and (``clipt_sha256``) these CLIPT weights."""
    if not path.exists():
        return None
    ckpt = read_kind(path, what, (kind,))
    if ckpt["config"] != dataclasses.asdict(config):
        raise ValueError(f"{path} was trained with another configuration; use another out")
    if clipt_sha256 is not None and ckpt.get("clipt_sha256") != clipt_sha256:
        raise ValueError(f"{path} was trained with other CLIPT weights than {config.clipt}; use another out")
    return ckpt


class TrainingLog:
    """``out/log.csv`` (started afresh at step 0, appended to by a resumed run) and, with
    ``tensorboard``, the same scalars as TensorBoard events in ``out/tb``. Disabled (``enabled``
    False: another DDP rank), rows go nowhere."""

    def __init__(self, out: Path, header: list[str], *, step: int, tensorboard: bool, enabled: bool = True):
        path = out / "log.csv"
        new = not path.exists() or step == 0
        # Closed by close() / the with block that owns the log.
        self._file = open(path if enabled else os.devnull, "w" if new else "a", newline="")  # noqa: SIM115
        self._csv = csv.writer(self._file)
        if new:
            self._csv.writerow(header)
        self.tensorboard = None
        if tensorboard and enabled:
            from torch.utils.tensorboard import SummaryWriter

            self.tensorboard = SummaryWriter(str(out / "tb"), purge_step=step or None)

    def row(self, values: list) -> None:
        """One CSV row, flushed (a crashed run keeps its log)."""
        self._csv.writerow(values)
        self._file.flush()

    def scalars(self, prefix: str, values: dict[str, float], step: int) -> None:
        """TensorBoard scalars ``prefix/name`` at ``step`` (nothing without TensorBoard)."""
        if self.tensorboard is not None:
            for name, value in values.items():
                self.tensorboard.add_scalar(f"{prefix}/{name}", value, step)

    def close(self) -> None:
        """Close the CSV file and the TensorBoard writer."""
        self._file.close()
        if self.tensorboard is not None:
            self.tensorboard.close()

    def __enter__(self) -> TrainingLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
