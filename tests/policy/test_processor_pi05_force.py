"""LeRobot finds pi05_force as a third-party policy and builds its processors offline."""

import torch

from fwbc.policy.configuration_pi05_force import tiny_config
from fwbc.policy.tokenizer import tiny_tokenizer, vocabulary


def test_lerobot_resolves_the_plugin():
    from lerobot.policies.factory import get_policy_class, make_policy_config, make_pre_post_processors
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # imports lerobot_policy_pi05_force (installed by `make`)
    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy

    assert get_policy_class("pi05_force") is PI05ForcePolicy
    cfg = make_policy_config("pi05_force", size_preset="tiny", tokenizer_name="fwbc:tiny", device="cpu")
    from conftest import tiny_features

    tiny_features(cfg)
    stats = {
        "observation.state": {
            k: torch.full((16,), v) for k, v in (("q01", -1.0), ("q99", 1.0), ("mean", 0.0), ("std", 1.0))
        },
        "action": {k: torch.full((16,), v) for k, v in (("q01", -2.0), ("q99", 2.0), ("mean", 0.0), ("std", 1.0))},
    }
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    raw = {
        "observation.state": torch.zeros(2, 16),
        "observation.images.base": torch.rand(2, 3, 32, 32),
        "observation.images.hand": torch.rand(2, 3, 32, 32),
        "observation.interaction_est": torch.rand(2, 13, 2),
        "observation.interaction_est_mask": torch.ones(2, 13, dtype=torch.bool),
        "task": ["open the door and drive through it", "touch the wall briefly"],
    }
    out = pre(raw)
    tokens = out["observation.language.tokens"]
    assert tokens.shape == (2, cfg.tokenizer_max_length)
    assert torch.equal(out["observation.interaction_est"], raw["observation.interaction_est"])  # not normalised
    words = tiny_tokenizer().convert_ids_to_tokens(tokens[0][out["observation.language.attention_mask"][0]])
    assert "<unk>" not in words and words[:2] == ["task", ":"] and "128" in words  # state 0 → bin 128
    unnorm = post(torch.zeros(2, 15, 16))
    assert torch.allclose(unnorm, torch.zeros(2, 15, 16), atol=1e-6)


def test_tiny_tokenizer_is_deterministic_and_small():
    assert vocabulary() == vocabulary() and len(vocabulary()) < tiny_config().tiny_vocab_size
