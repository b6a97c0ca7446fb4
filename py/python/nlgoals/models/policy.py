"""The CBC policymaker (thesis §3.3): per step [spec ; v_perc ; v_proprio] into a single-layer GRU
over packed sequences, then an action head. Padding never reaches the GRU, the head or the loss.
Optionally (``PolicyConfig.film``) the spec also modulates the perception's feature maps."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence

from nlgoals.frames import normalise
from nlgoals.models.actors import DiscreteActor, DLMLActor
from nlgoals.models.perception import ProprioEncoder, TileEncoder, VisionEncoder

ENCODERS = ("thesis", "tiles")


@dataclass
class PolicyConfig:
    """Sizes of a CBC policy (thesis defaults)."""

    #: Width of the specification vector (768 for CLIPT goals; the number of tasks for RCBC).
    spec_dim: int = 768
    #: GRU hidden size (thesis 2048).
    hidden_dim: int = 2048
    #: Perception output width.
    perception_dim: int = 64
    #: Proprioceptive indices (BabyAI: 1, the direction).
    proprio: int = 1
    #: "discrete" (BabyAI, 7 actions) or "dlml" (CALVIN, 7-D continuous).
    actor: str = "discrete"
    num_actions: int = 7
    num_mixtures: int = 10
    #: Put the specification on the sphere of radius sqrt(spec_dim) before the GRU. CLIPT's
    #: contrastive loss fixes only the heads' directions: their norms are arbitrary, tiny next to
    #: the perception's features and different per head (tabletop: visual 0.12, textual 0.21 for 2P,
    #: 0.90 for 1P), so raw goals are ignored in training and out of scale at evaluation.
    spec_sphere: bool = False
    #: Subtract the training goals' mean (``CBCPolicy.spec_mean``, set by the trainer) before the
    #: sphere. Goals of a frozen pre-trained text side's space share a large common direction
    #: (every instruction is "go to the ..."), so on the sphere the tasks differ only in a few
    #: small coordinates; centring leaves the part that tells them apart.
    spec_center: bool = False
    #: Radius of the sphere (None: sqrt(spec_dim), each coordinate of unit scale on average).
    spec_radius: float | None = None
    #: Perception network: "thesis" (Fig 3.2's convolutions) or "tiles" (``TileEncoder``: one
    #: vector per grid cell; gridworld frames only, a CPU-scale deviation).
    encoder: str = "thesis"
    #: Pixels per grid cell of the frames, for the "tiles" encoder (set from the training frames).
    tile_pixels: int = 8
    #: Residual FiLM blocks conditioned on the spec inside the encoder (0: the thesis, where the
    #: spec only enters the GRU). The "tiles" encoder has this many blocks either way; they are
    #: conditioned only with ``film``.
    film_blocks: int = 2
    #: Condition the encoder's blocks on the spec (FiLM) as well as feeding it to the GRU.
    film: bool = False


def pack_targets(targets: torch.Tensor, seq_lens: torch.Tensor) -> torch.Tensor:
    """(B, S, ...) padded targets in the row order of the policy's packed outputs."""
    return pack_padded_sequence(targets, seq_lens.cpu(), batch_first=True, enforce_sorted=False).data


def rcbc_spec(final_reward: torch.Tensor, task: torch.Tensor, num_tasks: int) -> torch.Tensor:
    """RCBC's specification vector: the reward times the one-hot task, (B, num_tasks)."""
    return final_reward.float().unsqueeze(-1) * nn.functional.one_hot(task.long(), num_tasks).float()


class CBCPolicy(nn.Module):
    """A conditioned behaviour-cloning policy: sequences in training (``forward`` on packed
    steps), one step at a time in rollouts (``step``, with the GRU state carried until ``reset``)."""

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        if config.encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {ENCODERS}, got {config.encoder!r}")
        film_dim = config.spec_dim if config.film else 0
        if config.encoder == "tiles":
            self.vision: nn.Module = TileEncoder(
                config.tile_pixels, out_dim=config.perception_dim, blocks=config.film_blocks, spec_dim=film_dim
            )
        else:
            blocks = config.film_blocks if config.film else 0
            self.vision = VisionEncoder(out_dim=config.perception_dim, spec_dim=film_dim, film_blocks=blocks)
        self.proprio = ProprioEncoder(config.proprio)
        in_dim = config.spec_dim + config.perception_dim + self.proprio.out_dim
        self.gru = nn.GRU(in_dim, config.hidden_dim, num_layers=1, batch_first=True)
        if config.actor == "discrete":
            self.actor: nn.Module = DiscreteActor(config.hidden_dim, config.num_actions)
        elif config.actor == "dlml":
            self.actor = DLMLActor(config.hidden_dim, config.num_actions, config.num_mixtures)
        else:
            raise ValueError(f"actor must be 'discrete' or 'dlml', got {config.actor!r}")
        self.hidden: torch.Tensor | None = None
        if config.spec_center:
            #: The training goals' mean, subtracted before the sphere (``spec_center``).
            self.register_buffer("spec_mean", torch.zeros(config.spec_dim))

    def _inputs(self, frames: torch.Tensor, proprio: torch.Tensor, spec: torch.Tensor) -> torch.Tensor:
        if frames.dtype == torch.uint8 and not getattr(self.vision, "reads_uint8", False):
            # Normalised here, after padding is dropped: half the work of normalising the batch.
            frames = normalise(frames)
        lead = frames.shape[:-3]
        spec = self.prepare_spec(spec)
        film = spec.reshape(-1, spec.shape[-1]) if self.config.film else None
        v = self.vision(frames.reshape(-1, *frames.shape[-3:]), film).reshape(*lead, -1)
        return torch.cat([spec, v, self.proprio(proprio)], dim=-1)

    def prepare_spec(self, spec: torch.Tensor) -> torch.Tensor:
        """The spec as the networks see it: float, centred with ``spec_center``, on the sphere
        (of ``spec_radius``) with ``spec_sphere``."""
        spec = spec.float()
        if self.config.spec_center:
            spec = spec - self.spec_mean
        if self.config.spec_sphere and spec.shape[-1] > 0:
            radius = self.config.spec_radius or spec.shape[-1] ** 0.5
            spec = nn.functional.normalize(spec, dim=-1) * radius
        return spec

    def perceive(self, frames: torch.Tensor, spec: torch.Tensor) -> dict[str, torch.Tensor]:
        """What the perception extracts from uint8 ``frames`` (N, 3, H, W) under ``spec`` (N, d):
        ``keypoints`` (the spatial softmax's coordinates) and ``features`` (what the GRU sees).
        For probes: where the agent and the objects can be read from."""
        reads_uint8 = getattr(self.vision, "reads_uint8", False)
        x = normalise(frames) if frames.dtype == torch.uint8 and not reads_uint8 else frames
        film = self.prepare_spec(spec) if self.config.film else None
        keypoints = self.vision.spatial_softmax(self.vision.feature_map(x, film))
        return {"keypoints": keypoints, "features": self.vision.head(keypoints)}

    def forward(self, frames: torch.Tensor, proprio: torch.Tensor, spec: torch.Tensor, seq_lens: torch.Tensor):
        """Actor outputs for every real step, in packed row order (see ``pack_targets``).

        ``frames`` (B, S, 3, H, W) uint8 (normalised here with CLIP's statistics) or normalised
        floats, ``proprio`` (B, S, P), ``spec`` (B, spec_dim)
        (one per sequence) or (B, S, spec_dim), ``seq_lens`` (B,). Only real frames are encoded."""
        b, s = frames.shape[:2]
        if spec.dim() == 2:
            spec = spec.unsqueeze(1).expand(b, s, spec.shape[-1])
        lens = seq_lens.cpu()
        if int(lens.max()) > s or int(lens.min()) < 1:
            raise ValueError(f"seq_lens must be in 1..{s}, got {lens.tolist()}")
        # Encode only the real steps, packed; the GRU consumes them packed too.
        rows = pack_padded_sequence(torch.arange(b * s).reshape(b, s), lens, batch_first=True, enforce_sorted=False)
        flat = rows.data
        inputs = self._inputs(
            frames.reshape(b * s, *frames.shape[2:])[flat],
            proprio.reshape(b * s, -1)[flat],
            spec.reshape(b * s, -1)[flat],
        )
        packed = torch.nn.utils.rnn.PackedSequence(inputs, rows.batch_sizes, rows.sorted_indices, rows.unsorted_indices)
        out, _ = self.gru(packed)
        return self.actor(out.data)

    def loss(self, out, actions: torch.Tensor, seq_lens: torch.Tensor) -> torch.Tensor:
        """The actor's loss against padded ``actions`` (B, S, ...), packed like the outputs."""
        return self.actor.loss(out, pack_targets(actions, seq_lens))

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Forget the GRU state: all of it, or the rows where ``mask`` (B,) is True."""
        if mask is None or self.hidden is None:
            self.hidden = None
        else:
            self.hidden = self.hidden * (~mask.bool()).to(self.hidden.dtype).view(1, -1, 1)

    def act(self, out, generator: torch.Generator | None = None) -> torch.Tensor:
        """Actions drawn from the actor's output ``out`` (``step``'s or ``forward``'s)."""
        return self.actor.act(out, generator=generator)

    def step(self, frame: torch.Tensor, proprio: torch.Tensor, spec: torch.Tensor):
        """One rollout step for a batch of envs: ``frame`` (B, 3, H, W), ``proprio`` (B, P),
        ``spec`` (B, spec_dim); returns the actor's output. The GRU state carries over."""
        x = self._inputs(frame.unsqueeze(1), proprio.unsqueeze(1), spec.unsqueeze(1))
        out, self.hidden = self.gru(x, self.hidden)
        return self.actor(out[:, 0])
