"""What the views draw with: the paper's figure colours, overlay polylines, PNG data for the page."""
from __future__ import annotations

import base64
import io
from dataclasses import dataclass

import numpy as np

__all__ = ["COLORS", "BASE_COLOR", "Overlay"]

#: The paper's figure colours: reference green, target blue, constraints orange; red, a stroke not followed.
COLORS = {
    "reference": "#1aa31a",
    "target": "#1f4fe0",
    "constraint": "#ff8c00",
    "previous": "#8fbf8f",
    "lasso": "#d01b8a",
    "live": "#1f4fe0",
    "missed": "#d0021b",
}
BASE_COLOR = (205, 190, 180)


@dataclass(frozen=True)
class Overlay:
    """A polyline drawn on the sketch layer.

    Parameters
    ----------
    points : (n, 3) world or (n, 2) pixel coordinates
        World polylines are re-projected whenever the camera moves; pixel
        polylines belong to the view they were drawn in.
    color : str
        CSS colour.
    width : float
        Line width, pixels.
    closed : bool
        Join the last point to the first (lassos).
    """

    points: np.ndarray
    color: str = COLORS["reference"]
    width: float = 2.5
    closed: bool = False
    dashed: bool = False


def _png_data(image: np.ndarray) -> str:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _rgb(color: str) -> tuple:
    """'#rrggbb' as an (r, g, b) tuple of 0..255."""
    color = color.lstrip("#")
    return tuple(int(color[i:i + 2], 16) for i in (0, 2, 4))
