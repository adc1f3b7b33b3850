"""Training-time image augmentation (fwbc.policy.augment)."""

import pytest
import torch

from fwbc.policy.augment import ImageAugment, colour_jitter, parse_augment, random_shift


def _images(b=6, h=12, w=10):
    torch.manual_seed(0)
    return torch.rand(b, 3, h, w)


def test_random_shift_is_a_translation_within_the_pad():
    img, pad = _images(), 3
    out = random_shift(img, pad, torch.Generator().manual_seed(1))
    assert out.shape == img.shape
    padded = torch.nn.functional.pad(img, (pad,) * 4, mode="replicate")
    offsets = []
    for i in range(img.shape[0]):  # each output is one window of the replicate-padded image
        hits = [
            (dy - pad, dx - pad)
            for dy in range(2 * pad + 1)
            for dx in range(2 * pad + 1)
            if torch.equal(out[i], padded[i, :, dy : dy + img.shape[2], dx : dx + img.shape[3]])
        ]
        assert len(hits) == 1
        offsets.append(hits[0])
    assert len(set(offsets)) > 1  # drawn per sample


def test_colour_jitter_bounds_and_identity():
    img = _images()
    out = colour_jitter(img, 0.3, 0.3, torch.Generator().manual_seed(2))
    assert out.min() >= 0 and out.max() <= 1 and not torch.allclose(out, img)
    assert torch.allclose(colour_jitter(img, 0.0, 0.0), img, atol=1e-6)


def test_augment_spares_the_hand_camera_shift_and_other_keys():
    batch = {
        "observation.images.base": _images(),
        "observation.images.hand": _images(),
        "observation.state": torch.zeros(6, 4),
    }
    out = ImageAugment(shift_px=3)(batch, torch.Generator().manual_seed(3))
    assert torch.equal(out["observation.images.hand"], batch["observation.images.hand"])
    assert not torch.equal(out["observation.images.base"], batch["observation.images.base"])
    assert out["observation.state"] is batch["observation.state"]
    jit = ImageAugment(brightness=0.2)(batch, torch.Generator().manual_seed(3))
    assert not torch.equal(jit["observation.images.hand"], batch["observation.images.hand"])
    assert ImageAugment()(batch) is batch  # nothing asked: the batch itself
    with pytest.raises(ValueError, match="expected"):
        ImageAugment(shift_px=2)({"observation.images.base": torch.zeros(2, 12, 10)})


def test_parse_augment():
    assert parse_augment("") == ImageAugment()
    assert parse_augment("shift=4, brightness=0.2,contrast=0.1") == ImageAugment(4, 0.2, 0.1)
    for bad in ("shift", "rotate=5", "shift=-1", "brightness=1.5"):
        with pytest.raises(ValueError):
            parse_augment(bad)
