"""The grains a frame leaves out, buried under nearer ones (render/grain_cull.py): the same as a
pair-by-pair count, and a frame that looks as it does with every grain drawn."""

import numpy as np
import pytest

from chahan.config import default_config
from chahan.geometry import RingGrid
from chahan.grains.solver import GrainParams, GrainSolver
from chahan.render.camera import OrbitCamera
from chahan.render.frame import FrameView
from chahan.render.grain_cull import buried_grains, buried_grains_reference
from chahan.render.offscreen import Offscreen
from chahan.render.renderer import Renderer
from chahan.render.settings import RenderSettings

W, H = 960, 540
CFG = default_config()


@pytest.mark.parametrize("depth, margin", [(1, 0.0), (2, 0.0), (2, 0.003), (3, 0.001)])
def test_buried_grains_is_the_pairwise_count(depth, margin):
    rng = np.random.default_rng(depth)
    pixels = rng.uniform(0.0, 60.0, (500, 2))
    distance = rng.uniform(0.4, 0.42, 500)
    got = buried_grains(pixels, distance, 6.0, depth, margin)
    np.testing.assert_array_equal(got, buried_grains_reference(pixels, distance, 6.0, depth, margin))
    assert 0 < got.sum() < len(got)


def loose_portion():
    """The default portion's 11 001 grains in loose layers in the frying pan, turned at random."""
    params = GrainParams.from_config(CFG)
    solver = GrainSolver(params, position=(0.0, CFG["pan.height_above_counter"], 0.0))
    solver.fill_pan(0)
    rng = np.random.default_rng(0)
    count = params.grain_count
    yaw, tilt = rng.uniform(0.0, 2.0 * np.pi, count), rng.normal(0.0, 0.3, count)
    axes = np.c_[np.cos(yaw) * np.cos(tilt), np.sin(tilt), np.sin(yaw) * np.cos(tilt)]
    return {"centres": solver.grain_positions(), "axes": axes, "length": CFG["grains.length"],
            "width": CFG["grains.width"]}, params.pan


def test_a_frame_without_the_buried_grains_looks_as_one_with_every_grain(gl_context):
    grains, pan = loose_portion()
    frame = FrameView(pan_origin=np.array([0.0, CFG["pan.height_above_counter"], 0.0]), grains=grains, pan_shape=pan)
    off = Offscreen(W, H, samples=0, ctx=gl_context)
    grid = RingGrid.build(CFG.pan.radius, 10)
    images, drawn = [], []
    for cull in (False, True):
        renderer = Renderer(gl_context, grid, CFG.pan.radius, CFG.pan.wall_height,
                            RenderSettings(width=W, height=H, samples=0, grain_cull=cull))
        off.begin()
        renderer.draw(frame, OrbitCamera(), off.viewport)
        images.append(off.read().astype(int))
        drawn.append(renderer.last_grain_count)
    off.resolve.release()
    every, culled = images
    rice = (every.min(axis=2) > 150).sum()  # the ivory grains' pixels
    changed = (np.abs(every - culled).max(axis=2) > 8).sum()
    assert rice > 20000
    assert changed < 0.001 * rice, (changed, rice)   # a few pixels in gaps between grains
    # and a tenth of these loose layers' grains left out (a quarter of a settled portion's)
    assert drawn[0] == len(grains["centres"]) and drawn[1] < 0.9 * drawn[0]
