"""A cheap appearance embedding for association: HSV colour histograms of a box. Pure numpy.

Deep re-identification features cost more than the whole tracker on one CPU core; clothing
colour is most of what tells two nearby people apart in a hall. Each box is sampled on a fixed
grid (so the cost does not depend on its size), inset from the box edges to skip background,
split into an upper (torso) and a lower (legs) half, and each half gets a hue x saturation
histogram for coloured pixels plus a value histogram for achromatic ones (grey, black, white
have no reliable hue). The concatenation is L2-normalized.
"""

from __future__ import annotations

import numpy as np

HUE_BINS = 8
SATURATION_BINS = 3
VALUE_BINS = 4
#: Pixels with saturation below this (0..1) are achromatic and go to the value histogram.
ACHROMATIC_SATURATION = 0.2
#: Samples per box: GRID_X columns by GRID_Y rows.
GRID_X, GRID_Y = 8, 16
#: Fraction of the box width/height skipped at each side (background, neighbours).
INSET_X, INSET_Y = 0.2, 0.08
#: Embedding length: two halves, each hue x saturation + value bins.
DIM = 2 * (HUE_BINS * SATURATION_BINS + VALUE_BINS)


def color_embeddings(image: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Appearance embeddings of people boxes in one frame.

    Args:
        image: ``(H, W, 3)`` uint8 BGR frame.
        boxes: ``(N, 4)`` boxes ``(x1, y1, x2, y2)`` [px]; parts outside the image are clamped.

    Returns:
        ``(N, DIM)`` float32, rows L2-normalized (a box entirely outside the image gives zeros).
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    out = np.zeros((len(boxes), DIM), dtype=np.float32)
    if len(boxes) == 0:
        return out
    height, width = image.shape[:2]
    fx = (np.arange(GRID_X) + 0.5) / GRID_X * (1 - 2 * INSET_X) + INSET_X
    fy = (np.arange(GRID_Y) + 0.5) / GRID_Y * (1 - 2 * INSET_Y) + INSET_Y
    xs = boxes[:, None, 0] + fx[None, :] * (boxes[:, None, 2] - boxes[:, None, 0])  # (N, GX)
    ys = boxes[:, None, 1] + fy[None, :] * (boxes[:, None, 3] - boxes[:, None, 1])  # (N, GY)
    inside = (
        ((xs >= 0) & (xs < width))[:, None, :] & ((ys >= 0) & (ys < height))[:, :, None]
    )  # (N, GY, GX)
    xi = np.clip(xs, 0, width - 1).astype(np.intp)
    yi = np.clip(ys, 0, height - 1).astype(np.intp)
    pixels = image[yi[:, :, None], xi[:, None, :]].astype(np.float32) / 255.0  # (N, GY, GX, 3)
    bins = _hsv_bins(pixels)  # (N, GY, GX) bin index within a half
    half = (np.arange(GRID_Y) >= GRID_Y // 2).astype(np.intp)  # 0 upper, 1 lower
    bins = bins + half[None, :, None] * (DIM // 2)
    rows = np.broadcast_to(np.arange(len(boxes))[:, None, None], bins.shape)
    np.add.at(out, (rows[inside], bins[inside]), 1.0)
    norms = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, norms, out=np.zeros_like(out), where=norms > 0)


def _hsv_bins(pixels: np.ndarray) -> np.ndarray:
    """Histogram bin of each BGR pixel in ``[0, 1]`` (``(..., 3)`` -> ``(...)`` int)."""
    blue, green, red = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    value = pixels.max(axis=-1)
    chroma = value - pixels.min(axis=-1)
    saturation = np.divide(chroma, value, out=np.zeros_like(value), where=value > 0)
    safe = np.where(chroma > 0, chroma, 1.0)
    hue = np.where(
        value == red,
        ((green - blue) / safe) % 6.0,
        np.where(value == green, (blue - red) / safe + 2.0, (red - green) / safe + 4.0),
    ) / 6.0  # [0, 1)
    hue_bin = np.minimum((hue * HUE_BINS).astype(np.intp), HUE_BINS - 1)
    sat_bin = np.minimum(
        ((saturation - ACHROMATIC_SATURATION) / (1 - ACHROMATIC_SATURATION) * SATURATION_BINS)
        .astype(np.intp), SATURATION_BINS - 1,
    )
    chromatic_bin = hue_bin * SATURATION_BINS + np.clip(sat_bin, 0, None)
    value_bin = HUE_BINS * SATURATION_BINS + np.minimum(
        (value * VALUE_BINS).astype(np.intp), VALUE_BINS - 1
    )
    return np.where(saturation >= ACHROMATIC_SATURATION, chromatic_bin, value_bin)
