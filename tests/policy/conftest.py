import logging

import pytest
import torch

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)  # torchcodec probe noise


@pytest.fixture(scope="session")
def policy_dataset(tmp_path_factory):
    """Three short touch episodes with 32 px cameras and the LeRobot export (real collection)."""
    from fwbc.cli import main

    out = tmp_path_factory.mktemp("policy_data")
    assert (
        main(["collect", "--task", "touch", "--episodes", "3", "--seed", "5", "--image-px", "32", "--out", str(out)])
        == 0
    )
    return out


def tiny_features(cfg, image_px: int = 32):
    from lerobot.configs import FeatureType, PolicyFeature

    cfg.input_features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (16,)),
        "observation.images.base": PolicyFeature(FeatureType.VISUAL, (3, image_px, image_px)),
        "observation.images.hand": PolicyFeature(FeatureType.VISUAL, (3, image_px, image_px)),
    }
    cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (16,))}
    return cfg


def model_batch(cfg, b: int = 3, seed: int = 0) -> dict:
    """A batch as the policy sees it after the processor (images in [0, 1], tokens, actions)."""
    g = torch.Generator().manual_seed(seed)
    n = cfg.tokenizer_max_length
    mask = torch.ones(b, n, dtype=torch.bool)
    mask[:, n // 2 :] = False
    batch = {
        "observation.images.base": torch.rand(b, 3, 32, 32, generator=g),
        "observation.images.hand": torch.rand(b, 3, 32, 32, generator=g),
        "observation.language.tokens": torch.randint(0, 300, (b, n), generator=g),
        "observation.language.attention_mask": mask,
        "action": torch.randn(b, cfg.chunk_size, 16, generator=g),
    }
    for tag in ("est", "gt"):
        batch[f"observation.interaction_{tag}"] = torch.rand(b, 13, 2, generator=g) * 5
        batch[f"observation.interaction_{tag}_mask"] = torch.ones(b, 13, dtype=torch.bool)
    return batch
