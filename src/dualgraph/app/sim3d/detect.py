"""Object detection on the rendered frames: the :class:`Detector` interface and the built-in colour
segmentation detector (connected components with :func:`scipy.ndimage.label`).

A YOLO adapter is not provided: the detector would need pretrained weights (a model built from its config
without weights detects nothing), and weights are never downloaded at run time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from scipy import ndimage


class Blob(NamedTuple):
    """One detected object in a frame: pixel centroid ``(row, col)``, area (pixels), bounding box
    ``(row0, col0, row1, col1)`` (exclusive ends)."""

    row: float
    col: float
    area: int
    bbox: tuple[int, int, int, int]


class Detector(Protocol):
    """Finds target objects in an RGB frame ``[H, W, 3]`` (uint8); returns one :class:`Blob` per object."""

    @property
    def name(self) -> str:
        """A short name for reports (a plain attribute satisfies it)."""
        ...

    def detect(self, rgb: np.ndarray) -> list[Blob]: ...


@dataclass(frozen=True)
class ColourDetector:
    """Pixels whose red channel is at least ``min_red`` and at least ``ratio`` times both green and blue form
    the mask; its 8-connected components of at least ``min_area`` pixels are the detections."""

    min_red: int = 90
    ratio: float = 2.0
    min_area: int = 4
    name: str = "colour"

    def __post_init__(self) -> None:
        if not 0 <= self.min_red <= 255:
            raise ValueError(f"ColourDetector.min_red: must be in [0, 255], got {self.min_red}")
        if self.ratio <= 1.0:
            raise ValueError(f"ColourDetector.ratio: must be > 1, got {self.ratio}")
        if self.min_area < 1:
            raise ValueError(f"ColourDetector.min_area: must be >= 1, got {self.min_area}")

    def mask(self, rgb: np.ndarray) -> np.ndarray:
        """The boolean target mask ``[H, W]``."""
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"rgb: expected an [H, W, 3] image, got shape {rgb.shape}")
        r, g, b = (rgb[:, :, k].astype(np.int32) for k in range(3))
        return (r >= self.min_red) & (r >= self.ratio * g) & (r >= self.ratio * b)

    def detect(self, rgb: np.ndarray) -> list[Blob]:
        mask = self.mask(rgb)
        labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
        if n == 0:
            return []
        idx = np.arange(1, n + 1)
        areas = ndimage.sum_labels(mask, labels, idx).astype(int)
        centres = ndimage.center_of_mass(mask, labels, idx)
        boxes = ndimage.find_objects(labels)
        out = []
        for area, (r, c), sl in zip(areas, centres, boxes, strict=True):
            if area >= self.min_area:
                bbox = (sl[0].start, sl[1].start, sl[0].stop, sl[1].stop)
                out.append(Blob(float(r), float(c), int(area), bbox))
        return out
