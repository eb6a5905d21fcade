"""Per-vertex colours for figures: deformer weights (eq. 4) and lasso regions (Figure 10's colouring)."""
from __future__ import annotations

import colorsys

import numpy as np

from .._validation import as_vector


def weight_colors(weights, selected=None) -> np.ndarray:
    """Articulation-weight colours of the paper's §3.2.1 (Figure 10).

    Selected vertices go from blue (weight 1) to black (weight 0); unselected
    vertices are white.

    Parameters
    ----------
    weights : (V,) float in [0, 1]
        Articulation weights (eq. 4).
    selected : (V,) bool, optional
        Vertices in the region of general interest; default ``weights > 0``.

    Returns
    -------
    colors : (V, 3) uint8
        RGB, ready for ``snapshot(..., vertex_colors=...)``.
    """
    weights = as_vector(weights, None, "weights")
    if weights.size and (weights.min() < 0 or weights.max() > 1):
        raise ValueError(f"weights must lie in [0, 1], got {weights.min():.3g}..{weights.max():.3g}")
    selected = weights > 0 if selected is None else _as_mask(selected, weights.size, "selected")
    colours = np.full((weights.size, 3), 255, dtype=np.uint8)
    colours[selected] = 0
    colours[selected, 2] = np.round(255 * weights[selected]).astype(np.uint8)
    return colours


def _as_mask(value, count: int, name: str) -> np.ndarray:
    mask = np.asarray(value)
    if mask.shape != (count,):
        raise ValueError(f"{name} must be a ({count},) boolean mask, got shape {mask.shape}")
    if mask.dtype != bool:
        raise TypeError(f"{name} must be a boolean mask, got dtype {mask.dtype}")
    return mask


def _region_hues(count: int) -> np.ndarray:
    """(count, 3) float distinct saturated colours in [0, 1] (golden-ratio hue steps)."""
    hues = (np.arange(count) * 0.618033988749895 + 0.58) % 1.0
    return np.array([colorsys.hsv_to_rgb(h, 0.85, 1.0) for h in hues]).reshape(count, 3)


def region_colors(weights, selected=None) -> np.ndarray:
    """Each deformer's region in its own hue, fading to black with weight (Figure 10).

    A vertex takes the hue of the deformer with the largest weight on it,
    scaled by that weight; vertices in no region are white.

    Parameters
    ----------
    weights : sequence of (V,) float in [0, 1]
        One articulation-weight array per deformer.
    selected : sequence of (V,) bool, optional
        Each deformer's region of general interest; default ``weights > 0``.

    Returns
    -------
    colors : (V, 3) uint8
        RGB.
    """
    if isinstance(weights, np.ndarray) and weights.ndim == 1:
        weights = [weights]
    arrays = [as_vector(w, None, f"weights[{k}]") for k, w in enumerate(weights)]
    if not arrays:
        raise ValueError("region_colors needs at least one weight array, got none")
    count = arrays[0].size
    stack = np.vstack([as_vector(w, count, f"weights[{k}]") for k, w in enumerate(arrays)])
    if stack.min() < 0 or stack.max() > 1:
        raise ValueError(f"weights must lie in [0, 1], got {stack.min():.3g}..{stack.max():.3g}")
    if selected is None:
        masks = stack > 0
    else:
        if len(selected) != len(arrays):
            raise ValueError(f"selected needs one mask per weight array ({len(arrays)}), got {len(selected)}")
        masks = np.vstack([_as_mask(m, count, f"selected[{k}]") for k, m in enumerate(selected)])
    best = np.argmax(np.where(masks, stack, -1.0), axis=0)
    columns = np.arange(count)
    inside = masks[best, columns]
    colours = np.ones((count, 3))
    colours[inside] = _region_hues(len(arrays))[best[inside]] * stack[best, columns][inside, None]
    return np.round(colours * 255).astype(np.uint8)
