"""Importing this registers the `pi05_force` policy type with LeRobot (see fwbc.policy)."""

from fwbc.policy.configuration_pi05_force import PI05ForceConfig, tiny_config

__all__ = ["PI05ForceConfig", "tiny_config"]
