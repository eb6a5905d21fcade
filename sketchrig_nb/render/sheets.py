"""Pictures side by side with labels: the before/after sheets of the docs and notebooks."""
from __future__ import annotations

import cv2
import numpy as np

from .overlays import _as_rgb255


def side_by_side(images, labels=None, *, gap=4, background=(255, 255, 255), font_scale=0.5) -> np.ndarray:
    """Tile pictures left to right, each with an optional label underneath.

    Parameters
    ----------
    images : sequence of (H_k, W_k, 3) uint8
        Pictures, e.g. from ``snapshot``; shorter ones are padded at the bottom.
    labels : sequence of str, optional
        One caption per picture, drawn centred below it.
    gap : int
        Pixels between pictures.
    background : (3,) RGB in 0..255
        Fill of gaps, padding and the label strip.
    font_scale : float
        OpenCV Hershey font scale of the labels (shrunk to fit narrow pictures).

    Returns
    -------
    image : (H, W, 3) uint8
    """
    images = [_as_image(image, f"images[{k}]") for k, image in enumerate(images)]
    if not images:
        raise ValueError("side_by_side needs at least one image, got none")
    if labels is not None:
        labels = [str(label) for label in labels]
        if len(labels) != len(images):
            raise ValueError(f"need one label per image ({len(images)}), got {len(labels)}")
    if int(gap) != gap or gap < 0:
        raise ValueError(f"gap must be a whole number of pixels >= 0, got {gap}")
    fill = np.asarray(_as_rgb255(background, "background")).astype(np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    strip = 0 if labels is None else int(round(30 * font_scale / 0.5))
    height = max(image.shape[0] for image in images) + strip
    width = sum(image.shape[1] for image in images) + gap * (len(images) - 1)
    canvas = np.empty((height, width, 3), dtype=np.uint8)
    canvas[:] = fill
    left = 0
    for k, image in enumerate(images):
        h, w = image.shape[:2]
        canvas[:h, left:left + w] = image
        if labels is not None and labels[k]:
            _put_label(canvas, labels[k], left, w, height - strip, strip, font, font_scale)
        left += w + gap
    return canvas


def _put_label(canvas, text, left, width, top, strip, font, font_scale):
    """Centre ``text`` in the strip ``[top, top + strip)`` under a picture of ``width`` pixels."""
    (text_w, text_h), _ = cv2.getTextSize(text, font, font_scale, 1)
    if text_w > width - 4:
        font_scale *= max(width - 4, 1) / text_w
        (text_w, text_h), _ = cv2.getTextSize(text, font, font_scale, 1)
    origin = (left + max((width - text_w) // 2, 0), top + (strip + text_h) // 2)
    cv2.putText(canvas, text, origin, font, font_scale, (0, 0, 0), 1, cv2.LINE_AA)


def _as_image(value, name: str) -> np.ndarray:
    image = np.asarray(value)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)  # greyscale: show it as such
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"{name} must be an (H, W, 3) RGB image, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise TypeError(f"{name} must be uint8, got dtype {image.dtype}")
    return np.ascontiguousarray(image[..., :3])
