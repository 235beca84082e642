"""A part's pictures as PNG bytes (OpenCV), drawn in the web process, never in the cycle.

:func:`height_map_png`: the top view's height raster in colour (turbo, 0 at the belt to
the highest point; grey where no point was seen), the fitted cuboid's outline drawn on
it with its L x W x H, and a colour bar in mm. x runs to the right and y up, as on the
belt seen from above. :func:`gray_png`: a camera image as it is.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

FONT = cv2.FONT_HERSHEY_SIMPLEX
SIDE_PX = 480
BAR_PX = 70
NO_POINT = (90, 90, 90)


def box_corners(box: dict) -> np.ndarray:
    """(4, 2) world mm corners of the box's footprint (``center``, ``length``, ``width``,
    ``yaw_deg``), in order around it."""
    cx, cy = float(box["center"][0]), float(box["center"][1])
    yaw = math.radians(float(box.get("yaw_deg", 0.0)))
    u = np.array([math.cos(yaw), math.sin(yaw)])
    v = np.array([-u[1], u[0]])
    half_l, half_w = 0.5 * float(box["length"]), 0.5 * float(box["width"])
    return np.array([[cx, cy] + sl * half_l * u + sw * half_w * v
                     for sl, sw in ((1, 1), (-1, 1), (-1, -1), (1, -1))])


def height_map_png(height: np.ndarray, origin, cell: float, box: dict | None) -> bytes:
    """``height`` (ny, nx) mm (NaN: no point), cell (0, 0)'s corner at ``origin`` mm, cells
    of ``cell`` mm; ``box`` the measurement's box or None."""
    height = np.asarray(height, dtype=np.float32)
    ny, nx = height.shape
    scale = SIDE_PX / max(nx, ny)
    seen = np.isfinite(height)
    top = float(np.nanmax(height)) if seen.any() else 1.0
    top = max(top, 1.0)
    level = np.clip(np.nan_to_num(height, nan=0.0) / top * 255.0, 0, 255).astype(np.uint8)
    colour = cv2.applyColorMap(level, cv2.COLORMAP_TURBO)
    colour[~seen] = NO_POINT
    colour = cv2.flip(colour, 0)  # row 0 is the lowest y: flip so y runs up
    size = (max(1, round(nx * scale)), max(1, round(ny * scale)))
    image = cv2.resize(colour, size, interpolation=cv2.INTER_NEAREST)
    canvas = np.full((max(size[1], 200) + 40, size[0] + BAR_PX, 3), 255, np.uint8)
    canvas[:size[1], :size[0]] = image
    if box is not None and "center" in box:
        corners = box_corners(box)
        px = np.stack([(corners[:, 0] - origin[0]) / cell * scale,
                       size[1] - (corners[:, 1] - origin[1]) / cell * scale], axis=1)
        cv2.polylines(canvas, [np.round(px).astype(np.int32)], True, (255, 255, 255), 3, cv2.LINE_AA)
        cv2.polylines(canvas, [np.round(px).astype(np.int32)], True, (0, 0, 0), 1, cv2.LINE_AA)
        text = (f"L {box['length']:.1f}  W {box['width']:.1f}  H {box['height']:.1f} mm"
                f"  Vn {box.get('volume', 0.0) / 1000.0:.1f} cm3")
        cv2.putText(canvas, text, (6, canvas.shape[0] - 14), FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    _colour_bar(canvas, size[0] + 12, top, min(size[1], canvas.shape[0] - 50))
    return encode_png(canvas)


def _colour_bar(canvas: np.ndarray, x: int, top: float, height_px: int) -> None:
    ramp = np.linspace(255, 0, max(height_px, 2)).astype(np.uint8)[:, None]
    bar = cv2.applyColorMap(np.repeat(ramp, 16, axis=1), cv2.COLORMAP_TURBO)
    canvas[10:10 + len(bar), x:x + 16] = bar[: canvas.shape[0] - 10]
    for frac in (0.0, 0.5, 1.0):
        y = int(10 + (1.0 - frac) * (len(bar) - 1))
        cv2.putText(canvas, f"{frac * top:.0f}", (x + 20, y + 4), FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(canvas, "mm", (x + 20, 10 + len(bar) + 16), FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)


def gray_png(image: np.ndarray) -> bytes:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        image = (image.astype(np.float32) * (255.0 / max(1.0, float(image.max())))).astype(np.uint8)
    return encode_png(image)


def encode_png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()
