"""Procedural textures: made in memory, tiled from one period, the texture SAPIEN would load from the PNG."""

import cv2
import numpy as np
import pytest
import sapien

from scod_bench.sim import assets

PATTERNS = ("checker", "stripes", "planks", "gradient", "plain")
COLORS = ((0.8123, 0.1, 0.333), (0.05, 0.9, 0.61))


@pytest.fixture(scope="module", autouse=True)
def renderer(session):
    """SAPIEN's renderer as the simulator makes it (a texture made first would claim the device its own way)."""


def _whole(pattern: str, colors, nx: int, ny: int, px: int) -> np.ndarray:
    """The texture computed texel by texel over the whole image, (h, w, 3) uint8."""
    h, w = ny * px, nx * px
    c0, c1 = np.array(colors[0]) * 255, np.array(colors[1]) * 255
    if pattern == "gradient":
        return assets._blend_texture(pattern, c0, c1, h, w, px, "0")
    return np.where(assets._selector(pattern, h, w, px)[..., None], c1, c0).astype(np.uint8)


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("px", [16, 32])
def test_a_tiled_texture_has_the_texels_of_the_whole_computation(pattern, px):
    for nx, ny in ((1, 1), (3, 7), (13, 5), (96, 2)):
        tiled = assets.texture_pixels(pattern, COLORS, nx, ny, px)
        assert tiled.shape == (ny * px, nx * px, 4) and tiled.dtype == np.uint8
        assert np.array_equal(tiled[..., :3], _whole(pattern, COLORS, nx, ny, px)), (nx, ny)
        assert (tiled[..., 3] == 255).all()


def test_noise_is_drawn_from_the_content_key_so_equal_colours_given_as_lists_or_tuples_differ_as_before():
    as_tuple = assets.texture_pixels("noise", COLORS, 4, 3)
    as_list = assets.texture_pixels("noise", [list(COLORS[0]), COLORS[1]], 4, 3)
    assert np.array_equal(as_tuple, assets.texture_pixels("noise", COLORS, 4, 3))
    assert not np.array_equal(as_tuple, as_list)


@pytest.mark.parametrize("pattern", ["planks", "noise"])
def test_the_array_texture_is_the_one_sapien_loads_from_the_same_image_as_a_png(pattern, tmp_path):
    pixels = assets.texture_pixels(pattern, COLORS, 5, 3)
    png = tmp_path / "t.png"
    cv2.imwrite(str(png), cv2.cvtColor(pixels[..., :3], cv2.COLOR_RGB2BGR))
    from_file = sapien.render.RenderTexture2D(str(png))
    ours = assets.make_texture(pattern, COLORS, 5, 3)
    for prop in ("format", "channels", "mipmap_levels", "is_srgb", "filter_mode", "address_mode", "width", "height"):
        assert getattr(ours, prop) == getattr(from_file, prop), prop
    assert np.array_equal(ours.download(), from_file.download())


def test_a_fixed_palette_texture_is_made_once_and_reused():
    first = assets.make_texture("checker", COLORS, 6, 6)
    assert assets.make_texture("checker", COLORS, 6, 6) is first


def test_a_randomized_scene_keeps_its_textures_for_itself_only():
    kept = assets.make_texture("stripes", COLORS, 2, 2)
    with assets.ephemeral_textures():
        inside = assets.make_texture("stripes", COLORS, 3, 3)
        assert assets.make_texture("stripes", COLORS, 3, 3) is inside
        assert assets.make_texture("stripes", COLORS, 2, 2) is not kept
    assert assets.make_texture("stripes", COLORS, 2, 2) is kept
    assert assets.make_texture("stripes", COLORS, 3, 3) is not inside


def test_the_kept_textures_stay_within_their_byte_budget(monkeypatch):
    monkeypatch.setattr(assets, "TEXTURE_CACHE_BYTES", 3 * 64 * 64 * 4)
    for k in range(6):
        assets.make_texture("checker", ((k / 10, 0, 0), (0, 0, 1)), 2, 2)  # 64 x 64 RGBA each
    assert assets._TEXTURES.nbytes <= 3 * 64 * 64 * 4
