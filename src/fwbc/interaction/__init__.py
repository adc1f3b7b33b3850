"""The causal interaction interface shared by the estimator, the policy and the compensation."""

from fwbc.interaction.buffer import BufferConfig, History, InteractionBuffer, histories_at
from fwbc.interaction.descriptor import ContactDescriptor, contact_descriptor_batch
from fwbc.interaction.wrench import (
    WrenchEstimate,
    WrenchProjectionConfig,
    WrenchProjector,
    dls_wrench,
    transform_wrench,
)

__all__ = [
    "BufferConfig",
    "History",
    "InteractionBuffer",
    "histories_at",
    "ContactDescriptor",
    "contact_descriptor_batch",
    "WrenchEstimate",
    "WrenchProjectionConfig",
    "WrenchProjector",
    "dls_wrench",
    "transform_wrench",
]
