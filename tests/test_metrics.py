"""Figures of a cycle: exact values on constructed signals."""
from __future__ import annotations

import numpy as np
import pytest

from cycle_runner.metrics import (corner_settling_times, corner_windows, path_curvature,
                                  push_variation_floor, settling_time, total_variation)
from cycle_runner.trajectory import rounded_rectangle

H = 1e-3


def test_total_variation_and_settling_time():
    u = np.array([[0.0, 1.0], [1.0, 1.0], [0.5, 3.0]])
    assert total_variation(u) == 1.0 + 0.5 + 2.0
    t = np.arange(6) * 0.1
    e = np.array([[0.5], [0.002], [0.0005], [0.002], [0.0001], [0.0]])
    assert settling_time(t, e, 1e-3) == pytest.approx(0.4)      # the last excursion ends at 0.3 s
    assert settling_time(t, np.full((6, 1), 0.01), 1e-3) == float("inf")


def test_curvature_of_a_circle_is_one_over_its_radius():
    s = np.arange(4000) / 4000
    x = np.column_stack([0.03 * np.cos(2 * np.pi * s), 0.03 * np.sin(2 * np.pi * s), np.zeros_like(s)])
    assert np.allclose(path_curvature(x, H), 1 / 0.03, rtol=1e-5)


def test_a_rounded_rectangle_has_four_corners_of_its_radius():
    s = np.arange(8000) / 8000
    x = rounded_rectangle(s, (0.2, 0.0, 0.12), (0.10, 0.08), 0.01)
    windows = corner_windows(x, H, min_curvature=50.0)
    assert len(windows) == 4
    kappa = path_curvature(x, H)
    for a, b in windows:
        assert np.median(kappa[a:b]) == pytest.approx(100.0, rel=1e-3)   # 1 / (10 mm)
    # arc length by corners: four quarter circles of the perimeter's share
    perimeter = 2 * (0.10 + 0.08) - 8 * 0.01 + 2 * np.pi * 0.01
    assert sum(b - a for a, b in windows) / len(s) == pytest.approx(2 * np.pi * 0.01 / perimeter, abs=2e-3)


def test_corner_settling_times():
    err = np.zeros(100)
    windows = [(10, 20), (50, 60), (90, 95)]
    err[12:27] = 1e-4          # leaves 10 um at 12, peaks, is back below 17 steps after the start
    err[15] = 2e-4
    err[55:90] = 1e-4          # not back before the third corner
    # the third corner stays within the tolerance
    assert corner_settling_times(err, windows, H) == [pytest.approx(17 * H), float("inf"), 0.0]


def test_push_variation_floor():
    floor = push_variation_floor(np.array([20.0, 22.0, 22.0, 18.0]), 2e-3)
    assert floor.tolist() == pytest.approx([2e-3, 2 / 22 * 2e-3, 0.0, 4 / 18 * 2e-3])
