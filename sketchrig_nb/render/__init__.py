"""Static snapshots of a mesh, without a browser or a GPU.

``snapshot`` draws a shaded, z-buffered picture of a triangle mesh exactly as a
:class:`~sketchrig_nb.camera.Camera` sees it, and overlays curves, strokes and
points as the paper's figures do (curves on top, never hidden by the surface).

Pixel convention: the same as ``Camera.project``. Pixel ``(i, j)`` (row,
column) covers ``[j, j+1) x [i, i+1)`` in projected coordinates and is sampled
at its centre ``(j + 0.5, i + 0.5)``; a vertex that projects to ``(x, y)`` is
drawn in pixel ``(floor(y), floor(x))``.

How the rasteriser works (all numpy, no Python loop over triangles):

1. Vertices go through ``camera.project``; triangles with a vertex in front of
   the near plane (or wholly beyond the far plane) are culled.
2. Each triangle gets the box of pixel centres it may cover. Triangles are
   grouped by box size, rounded up to a short ladder of sizes (1, 2, 3, 4, 6,
   8, 12, ...), so one group is a dense ``(triangles, box pixels)`` array on
   which the three edge functions (the screen-space barycentric coordinates)
   are evaluated at once. Groups are cut into batches of about a million
   samples to bound memory. Covered samples become *fragments*.
3. Depth is interpolated perspective-correctly (``1/depth`` is linear in
   screen space). The z-buffer keeps, per pixel, the fragment with the least
   depth: depth (float32 bits, which order like the floats for positive
   values) and fragment number are packed into one int64 key and reduced with
   ``np.minimum.at``, which also breaks exact ties deterministically.
4. The winners' perspective-correct barycentrics interpolate normals and
   colours; shading is Lambert from a headlight plus ambient, two-sided.
"""
from .colors import region_colors, weight_colors
from .overlays import CONSTRAINT_COLOR, REFERENCE_COLOR, TARGET_COLOR
from .raster import id_buffer, render_buffers
from .sheets import side_by_side
from .snapshot import snapshot

__all__ = [
    "snapshot", "render_buffers", "id_buffer", "weight_colors", "region_colors", "side_by_side",
    "REFERENCE_COLOR", "TARGET_COLOR", "CONSTRAINT_COLOR",
]
