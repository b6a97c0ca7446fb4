"""Model building blocks: CLIPT's trajectory heads and loss (thesis §3.4), and the CBC policy
(thesis §3.3): the perception encoders (the thesis' network and a tile-aligned one, either
optionally FiLM-conditioned), the GRU policymaker over packed sequences, and the discrete
and DLML action heads; and the policies evaluation loads by checkpoint kind, with the interface
it drives them through (``registry``)."""

from nlgoals.models.actors import DiscreteActor, DLMLActor, dlml_log_prob
from nlgoals.models.clipt import CLIPT, CLIPTConfig, contrastive_loss
from nlgoals.models.perception import FiLMBlock, ProprioEncoder, SpatialSoftmax, TileEncoder, VisionEncoder
from nlgoals.models.policy import CBCPolicy, PolicyConfig, pack_targets, rcbc_spec

__all__ = [
    "CLIPT",
    "CBCPolicy",
    "CLIPTConfig",
    "DLMLActor",
    "DiscreteActor",
    "FiLMBlock",
    "PolicyConfig",
    "ProprioEncoder",
    "SpatialSoftmax",
    "TileEncoder",
    "VisionEncoder",
    "contrastive_loss",
    "dlml_log_prob",
    "pack_targets",
    "rcbc_spec",
]
