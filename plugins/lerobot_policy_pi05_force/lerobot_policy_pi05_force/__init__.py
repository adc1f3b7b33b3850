"""Importing this registers the `pi05_force` policy type with LeRobot (see fwbc.policy)."""

from fwbc.policy.configuration_pi05_force import PI05ForceConfig, tiny_config
from fwbc.policy.processor_pi05_force import FwbcTokenizerProcessorStep  # registers the saved pipeline's step

__all__ = ["PI05ForceConfig", "FwbcTokenizerProcessorStep", "tiny_config"]
