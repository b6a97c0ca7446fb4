"""Policy building blocks (thesis §3.3, reference spec §2): the perception encoder, the GRU
policymaker over packed sequences, and the discrete and DLML action heads."""

from nlgoals.models.actors import DiscreteActor, DLMLActor, dlml_log_prob
from nlgoals.models.perception import ProprioEncoder, SpatialSoftmax, VisionEncoder
from nlgoals.models.policy import CBCPolicy, PolicyConfig, pack_targets, rcbc_spec

__all__ = [
    "CBCPolicy",
    "DLMLActor",
    "DiscreteActor",
    "PolicyConfig",
    "ProprioEncoder",
    "SpatialSoftmax",
    "VisionEncoder",
    "dlml_log_prob",
    "pack_targets",
    "rcbc_spec",
]
