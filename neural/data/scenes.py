"""Top-down scene images: a layout as a camera over the counter sees it at the first frame.

:func:`render_scene` paints every region of a :class:`~ltlkit.workspace.Workspace` in the colour
of its object class (:func:`class_colors`: the embedded kitchen's colours, a few made easier to
see; a distractor ``bowl_2`` looks like a bowl), later regions over earlier ones (file order:
the counter first, the burners over the stove), on a floor colour, under a soft light gradient
with a little sensor noise. Light and noise are seeded from the layout's content hash, so an
image is a pure function of the layout.

Image convention: ``scene[r, c]`` is the pixel centred at workspace point
``x = (c + 0.5) / size``, ``y = 1 - (r + 0.5) / size`` (the robot's side at the bottom of the
image, the shelf at the top), the same frame as the gesture keypoints
(:mod:`.gestures`): a keypoint ``(x, y)`` falls on pixel ``(row, col) = ((1 - y) * size,
x * size)``.

No pretrained CNN weights can be had offline in this project, so the scene encoder
(``ltlkit.neural.models``) is a small CNN trained from scratch on these images.
"""
from __future__ import annotations

import functools

import numpy as np

from ltlkit.errors import ConfigError
from ltlkit.neural.data.layouts import region_class
from ltlkit.workspace import Workspace

__all__ = ["FLOOR", "SCENE_SIZE", "class_colors", "pixel_points", "render_scene"]

SCENE_SIZE = 64
FLOOR = (92, 86, 80)  # RGB of everything outside the regions (the kitchen floor)


# classes whose plotting colour would vanish in a camera image (a white bowl on a cream
# counter, grey knobs beside a grey knife): the camera sees these colours instead
_CAMERA = {"bowl": (96, 150, 205), "spoon": (176, 128, 80), "knob_left": (64, 68, 74),
           "knob_right": (64, 68, 74)}


@functools.cache
def class_colors() -> dict[str, tuple[int, int, int]]:
    """RGB (0-255) per object class: the embedded kitchen's region colours, a few made
    distinct from their surroundings."""
    out = {}
    for r in Workspace.kitchen().regions:
        hexa = (r.color or "#808080").lstrip("#")
        out[r.name] = (int(hexa[0:2], 16), int(hexa[2:4], 16), int(hexa[4:6], 16))
    return {**out, **_CAMERA}


def pixel_points(size: int = SCENE_SIZE, bounds: tuple = ((0.0, 0.0), (1.0, 1.0))
                 ) -> np.ndarray:
    """Workspace points ``(size, size, 2)`` at the pixel centres (row 0 = the top, high y)."""
    (x0, y0), (x1, y1) = bounds
    c = (np.arange(size) + 0.5) / size  # (size,)
    xs = x0 + c * (x1 - x0)
    ys = y1 - c * (y1 - y0)
    gx, gy = np.meshgrid(xs, ys)  # (size, size) each
    return np.stack([gx, gy], axis=-1)


def render_scene(workspace: Workspace, size: int = SCENE_SIZE, *, noise: float = 4.0,
                 light: float = 0.12) -> np.ndarray:
    """The top-down image ``(size, size, 3)`` uint8 of a 2-D workspace (see the module doc).

    ``noise``: std of the per-pixel sensor noise (0-255 scale); ``light``: the strength of the
    light gradient (0 = flat).
    """
    if workspace.dim != 2:
        raise ConfigError(f"render_scene needs a 2-D workspace, got {workspace.dim}-D")
    if size < 8:
        raise ConfigError(f"render_scene needs size >= 8, got {size}")
    pts = pixel_points(size, workspace.bounds).reshape(-1, 2)  # (P, 2)
    member = workspace.membership(pts)  # (P, n_regions)
    colors = class_colors()
    palette = np.array([FLOOR] + [colors.get(region_class(r), (128, 128, 128))
                                  for r in workspace.regions], dtype=np.float64)  # (n + 1, 3)
    n = member.shape[1]
    # the last region (in file order) that contains the pixel, 0 for the floor
    top = np.where(member.any(1), n - np.argmax(member[:, ::-1], axis=1), 0)  # (P,)
    img = palette[top].reshape(size, size, 3)
    rng = np.random.default_rng(int(workspace.content_hash()[:16], 16))
    angle = rng.uniform(0, 2 * np.pi)
    grid = pixel_points(size).reshape(size, size, 2) - 0.5  # (size, size, 2)
    gain = 1.0 + light * (grid @ np.array([np.cos(angle), np.sin(angle)]))  # (size, size)
    img = img * gain[..., None] * rng.uniform(0.95, 1.05)
    img += rng.normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)
