"""Training-time image augmentation for `fwbc policy train --augment` (issue 14).

LeRobot 0.6.1's π0.5 port has no augmentation (its `image_transforms` are off by default), while
openpi trains π0.5 with a 95 % random crop and ±5° rotation on the scene cameras and colour jitter
on all of them, and Diffusion Policy with a ≈ 90 % random crop. Here the two cheapest of those:

- `shift=N`: DrQ-style random translation by up to ±N pixels (edges replicate-padded, so the image
  keeps its size and π0.5's own resize-with-pad is unchanged), drawn per sample and per camera, on
  every camera except the hand camera (as openpi: the wrist view's gripper-to-object geometry is the
  grasp signal);
- `brightness=b`, `contrast=c`: per sample and camera, x ← (x − m)·U(1 − c, 1 + c) + m then
  x ← x·U(1 − b, 1 + b), clipped to [0, 1] (m: the image's mean).

Images are (B, 3, H, W) floats in [0, 1], as `PolicyDataset` serves them; nothing is applied at
inference. The spec string is parsed here (`parse_augment`) and stored in the training state.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

IMAGE_PREFIX = "observation.images."
NO_SHIFT_CAMERAS = ("hand",)


@dataclass(frozen=True)
class ImageAugment:
    shift_px: int = 0
    brightness: float = 0.0
    contrast: float = 0.0

    def __post_init__(self):
        if self.shift_px < 0 or not 0 <= self.brightness < 1 or not 0 <= self.contrast < 1:
            raise ValueError(f"augmentation out of range: {self}")

    @property
    def active(self) -> bool:
        return self.shift_px > 0 or self.brightness > 0 or self.contrast > 0

    def __call__(self, batch: dict, generator: torch.Generator | None = None) -> dict:
        """A copy of `batch` with every image key augmented (other keys shared, not copied)."""
        if not self.active:
            return batch
        out = dict(batch)
        for key, img in batch.items():
            if not key.startswith(IMAGE_PREFIX):
                continue
            if img.ndim != 4 or img.shape[1] != 3:
                raise ValueError(f"{key}: expected (B, 3, H, W) images, got {tuple(img.shape)}")
            if self.shift_px and key[len(IMAGE_PREFIX) :] not in NO_SHIFT_CAMERAS:
                img = random_shift(img, self.shift_px, generator)
            if self.contrast or self.brightness:
                img = colour_jitter(img, self.brightness, self.contrast, generator)
            out[key] = img
        return out


def random_shift(img: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Translate each image by an integer offset in [-pad, pad]² (replicate padding, same size)."""
    b, _, h, w = img.shape
    padded = F.pad(img, (pad, pad, pad, pad), mode="replicate")
    dx, dy = torch.randint(0, 2 * pad + 1, (2, b), generator=generator).tolist()
    return torch.stack([padded[i, :, dy[i] : dy[i] + h, dx[i] : dx[i] + w] for i in range(b)])


def colour_jitter(
    img: torch.Tensor, brightness: float, contrast: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    b = img.shape[0]
    u = torch.rand((2, b, 1, 1, 1), generator=generator).to(img)
    c = 1 + contrast * (2 * u[0] - 1)
    k = 1 + brightness * (2 * u[1] - 1)
    mean = img.mean(dim=(1, 2, 3), keepdim=True)
    return (((img - mean) * c + mean) * k).clamp(0.0, 1.0)


def parse_augment(spec: str) -> ImageAugment:
    """'shift=4,brightness=0.2,contrast=0.2' → ImageAugment; '' → no augmentation."""
    fields = {"shift": ("shift_px", int), "brightness": ("brightness", float), "contrast": ("contrast", float)}
    kw = {}
    for part in filter(None, (p.strip() for p in spec.split(","))):
        name, _, value = part.partition("=")
        if name not in fields or not value:
            raise ValueError(f"--augment: {part!r} is not one of shift=N, brightness=B, contrast=C")
        field, cast = fields[name]
        kw[field] = cast(value)
    return ImageAugment(**kw)
