"""π0.5 with force tokens (`pi05_force`) as a LeRobot policy, size presets, training and offline evaluation.

LeRobot resolves a policy from its registered config by file naming convention:
configuration_pi05_force.py (PI05ForceConfig, registered as "pi05_force"), modeling_pi05_force.py
(PI05ForcePolicy) and processor_pi05_force.py (make_pi05_force_pre_post_processors). The plugin
distribution `lerobot_policy_pi05_force` (plugins/) imports the config so that LeRobot's own scripts
(`lerobot-train --policy.type=pi05_force …`) find it.
"""
