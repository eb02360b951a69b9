"""The analytic pan against a brute-force reference: the nearest point of a densely sampled
mid-curve, found by exhaustive search, at random points around each pan."""

import math

import numpy as np
import pytest

from chahan.config import load_config
from chahan.grains.pan import PanShape, distance, frying_pan, pan_from_config, thesis_pan, wok


def _reference(shape: PanShape, point) -> float:
    curve = shape.mid_curve(40000)
    rho = math.hypot(point[0], point[2])
    return float(np.hypot(curve[:, 0] - rho, curve[:, 1] - point[1]).min()) - 0.5 * shape.thickness


@pytest.mark.parametrize("shape", [frying_pan(), wok(), thesis_pan(0.12, 0.05)], ids=lambda s: s.name)
def test_distance_matches_a_dense_search(shape):
    rng = np.random.default_rng(19)
    params = shape.params
    top = shape.rim_radius + 0.03
    for point in rng.uniform([-top, -0.03, -top], [top, shape.depth + 0.03, top], (400, 3)):
        d, nx, ny, nz = distance(params, *point)
        # the sampled curve's chord error is below 1e-7 m at 40 000 samples a piece
        assert d == pytest.approx(_reference(shape, point), abs=2e-7)
        assert math.isclose(nx * nx + ny * ny + nz * nz, 1.0, abs_tol=1e-12)
        # the normal is the distance's gradient: a step along it adds its length
        step = 1e-5
        moved = distance(params, point[0] + step * nx, point[1] + step * ny, point[2] + step * nz)[0]
        if abs(d) > 2 * step:
            assert moved - d == pytest.approx(step, rel=1e-3)


@pytest.mark.parametrize("shape", [frying_pan(), wok(), thesis_pan(0.12, 0.05)], ids=lambda s: s.name)
def test_dimensions_are_a_cooks_pan(shape):
    across = 2 * shape.rim_radius
    if shape.name == "frying":
        assert 0.24 <= across <= 0.26 and 0.04 <= shape.depth <= 0.05
        assert shape.inner_radius_at(0.0) == pytest.approx(shape.bottom_radius)
    elif shape.name == "wok":
        assert 0.33 <= across <= 0.36 and shape.depth == pytest.approx(0.10)
    else:  # the thesis's cylinder: R = 12 cm, Y_S = 5 cm, the wall vertical
        assert across == pytest.approx(0.24) and shape.depth == pytest.approx(0.05)
        assert shape.inner_radius_at(0.03) == pytest.approx(0.12)
    # the inner surface: on it, a point is half the thickness from the mid-surface
    for y in np.linspace(0.001, shape.depth - 0.001, 9):
        d = distance(shape.params, shape.inner_radius_at(y), y, 0.0)[0]
        assert d == pytest.approx(0.0, abs=1e-12)


def test_inside_the_metal_is_negative_and_above_the_bottom_positive():
    shape = frying_pan(0.003)
    p = shape.params
    assert distance(p, 0.0, -0.0015, 0.0)[0] == pytest.approx(-0.0015)   # mid-metal
    assert distance(p, 0.01, 0.004, 0.02)[0] == pytest.approx(0.004)      # above the bottom
    d, nx, ny, nz = distance(p, 0.0, 0.004, 0.0)                          # on the axis
    assert (nx, ny, nz) == (0.0, 1.0, 0.0)


def test_config_picks_the_pan():
    assert pan_from_config(load_config()).name == "frying"
    wok_pan = pan_from_config(load_config(overrides={"pan.shape": "wok", "pan.thickness": 0.002}))
    assert wok_pan.name == "wok" and wok_pan.thickness == 0.002
    thesis = pan_from_config(load_config(overrides={"pan.shape": "thesis", "pan.radius": 0.1}))
    assert thesis.name == "thesis" and thesis.rim_radius == pytest.approx(0.1)
