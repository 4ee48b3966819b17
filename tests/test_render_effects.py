"""Renderer determinism and camera effects (exposure/white balance per robot, blur, noise, JPEG)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from hil.render.camera_spec import CameraSpec
from hil.render.renderer import Renderer
from hil.render.samples import random_snapshot, sample_obstacles

OBSTACLES = sample_obstacles()


def renderer(seed: int, **spec: object) -> Renderer:
    snapshot = random_snapshot(6, 1, obstacles=OBSTACLES)
    return Renderer(CameraSpec(**spec), snapshot.venue, OBSTACLES, seed)


def test_same_seed_same_bytes() -> None:
    snapshot = random_snapshot(12, 4, obstacles=OBSTACLES)
    first = [renderer(7).render(snapshot, rid) for rid in range(4)]
    second = [renderer(7).render(snapshot, rid) for rid in range(4)]
    for a, b in zip(first, second, strict=True):
        assert a.jpeg() == b.jpeg()
        assert np.array_equal(a.image, b.image)
        assert a.people == b.people


def test_other_seed_other_noise_and_textures() -> None:
    snapshot = random_snapshot(6, 4, obstacles=OBSTACLES)
    assert not np.array_equal(renderer(7).render(snapshot, 0).image,
                              renderer(8).render(snapshot, 0).image)


def test_robots_differ_in_exposure_and_white_balance() -> None:
    """Two robots at the same pose see the same scene with different colour rendition."""
    snapshot = random_snapshot(6, 4, obstacles=OBSTACLES)
    twin = dataclasses.replace(snapshot.robots[0], id=9)
    scene = dataclasses.replace(snapshot, robots=(snapshot.robots[0], twin))
    r = renderer(7, noise_sigma=0.0)
    a, b = r.render(scene, 0).image.astype(float), r.render(scene, 9).image.astype(float)
    ratio = b.reshape(-1, 3).mean(axis=0) / a.reshape(-1, 3).mean(axis=0)
    assert np.abs(ratio - 1).max() > 0.01
    assert np.ptp(ratio) > 0.005  # not only brightness: the channels move differently


def test_turning_smears_horizontally() -> None:
    snapshot = random_snapshot(6, 4, obstacles=OBSTACLES)
    turning = dataclasses.replace(snapshot.robots[0], w=1.2)
    fast = dataclasses.replace(snapshot, robots=(turning,))
    still = dataclasses.replace(snapshot, robots=(dataclasses.replace(turning, w=0.0),))
    r = renderer(7, noise_sigma=0.0)

    def horizontal_detail(image: np.ndarray) -> float:
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(float)
        return float(np.abs(np.diff(grey, axis=1)).mean())

    assert horizontal_detail(r.render(fast, 0).image) < 0.8 * horizontal_detail(
        r.render(still, 0).image)


def test_noise_has_the_configured_spread() -> None:
    snapshot = random_snapshot(0, 4)
    clean = renderer(7, noise_sigma=0.0).render(snapshot, 0).image.astype(float)
    noisy = renderer(7, noise_sigma=6.0).render(snapshot, 0).image.astype(float)
    assert np.std(noisy - clean) == np.std(noisy - clean)  # finite
    assert 4.5 < float(np.std(noisy - clean)) < 7.0


def test_jpeg_quality_follows_the_spec() -> None:
    snapshot = random_snapshot(6, 4, obstacles=OBSTACLES)
    small = renderer(7, jpeg_quality=30).render(snapshot, 0).jpeg()
    large = renderer(7, jpeg_quality=95).render(snapshot, 0).jpeg()
    assert len(small) < len(large)
    decoded = cv2.imdecode(np.frombuffer(large, np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (480, 640, 3)
