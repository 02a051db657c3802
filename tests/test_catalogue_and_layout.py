"""The catalogue is data with ids; layouts are pure functions of their config."""

import pytest

from scod_bench.catalogue import load_catalogue
from scod_bench.core.errors import CatalogueError, ConfigError
from scod_bench.sim.layout import SceneConfig, build_layout


def test_catalogue_has_two_families_two_palettes_and_two_disjoint_object_sets():
    cat = load_catalogue()
    assert len(cat.families) >= 2 and len(cat.palettes) >= 2
    a, b = set(cat.object_set("set-a")), set(cat.object_set("set-b"))
    assert a and b and not (a & b)


def test_catalogue_ships_real_maniskill_meshes_for_furniture_and_objects():
    cat = load_catalogue()
    assert {"table", "kitchen-counter"} <= {f.id for f in cat.furniture.values() if f.kind == "mesh"}
    assert {"apple", "bowl", "beaker", "bottle", "cardboard-box"} <= {o.id for o in cat.objects.values() if o.kind == "mesh"}


def test_same_config_gives_identical_layout():
    assert build_layout(SceneConfig("studio", 7)) == build_layout(SceneConfig("studio", 7))


def test_different_scene_seeds_give_different_layouts():
    assert build_layout(SceneConfig("apartment", 1)).walls != build_layout(SceneConfig("apartment", 2)).walls


@pytest.mark.parametrize("family", ["apartment", "studio", "loft"])
def test_layout_has_rooms_walls_furniture_and_objects(family):
    lay = build_layout(SceneConfig(family, 3))
    assert lay.rooms and lay.walls and lay.objects
    assert any(w.exterior for w in lay.walls)
    if len(lay.rooms) > 1:
        assert any(not w.exterior for w in lay.walls)


def test_objects_come_only_from_the_chosen_set():
    cat = load_catalogue()
    lay = build_layout(SceneConfig("apartment", 4, object_set="set-b"))
    assert {o.family_id for o in lay.objects} <= set(cat.object_set("set-b"))


def test_unknown_family_names_the_known_ones():
    with pytest.raises(CatalogueError, match="unknown scene family 'castle'.*apartment"):
        build_layout(SceneConfig("castle", 0))


def test_unknown_palette_and_object_set_are_rejected():
    with pytest.raises(CatalogueError, match="palette"):
        build_layout(SceneConfig("apartment", 0, palettes=("neon",)))
    with pytest.raises(CatalogueError, match="object set"):
        build_layout(SceneConfig("apartment", 0, object_set="set-z"))


def test_negative_scene_seed_is_rejected():
    with pytest.raises(ConfigError):
        build_layout(SceneConfig("apartment", -1))


def test_mesh_proportions_in_the_catalogue_match_the_mesh_files():
    import numpy as np

    from scod_bench.sim.assets import mesh_info

    for fam in load_catalogue().objects.values():
        if fam.kind != "mesh":
            continue
        info = mesh_info(fam.file, fam.up_axis)
        ext = np.array(info.hi) - np.array(info.lo)
        assert np.allclose(ext / ext.max(), fam.proportions, atol=0.01), fam.id


def test_object_heights_follow_their_proportions():
    lay = build_layout(SceneConfig("apartment", 2))
    for o in lay.objects:
        assert 0 < o.height <= o.size + 1e-9
