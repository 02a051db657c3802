"""Domain randomization (train-dr): a look redrawn per tuple, the geometry and the other splits untouched."""

import json

import numpy as np
import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.generation.splits import list_splits, load_spec
from scod_bench.sim.layout import SceneConfig, build_layout
from scod_bench.sim.randomize import Randomization, kelvin_rgb, randomize_layout


@pytest.fixture(scope="module")
def layout():
    return build_layout(SceneConfig("apartment", 3))


def _look(layout, seed):
    return randomize_layout(layout, Randomization(), np.random.default_rng(seed))


def test_the_geometry_stays_and_the_appearance_changes(layout):
    out, look = _look(layout, 0)
    assert [w.rect for w in out.walls] == [w.rect for w in layout.walls]
    assert [f.rect for f in out.furniture] == [f.rect for f in layout.furniture]
    assert [w.color for w in out.walls] != [w.color for w in layout.walls]
    assert out.lighting != layout.lighting and out.palette == "randomized"
    assert {w.pattern for w in out.walls} <= set(Randomization().patterns)
    assert 35.0 <= look.fov_deg <= 60.0 and abs(look.head_pan) <= 0.1


def test_the_same_stream_gives_the_same_look_and_another_a_different_one(layout):
    assert _look(layout, 5) == _look(layout, 5)
    assert _look(layout, 5) != _look(layout, 6)


def test_objects_keep_their_families_and_distractors_land_on_free_floor(layout):
    out, _ = _look(layout, 1)
    before = {o.name: o for o in layout.objects}
    for o in out.objects:
        if o.name in before:
            assert o.family_id == before[o.name].family_id
            assert 0.79 * before[o.name].size <= o.size <= 1.26 * before[o.name].size
    extra = [o for o in out.objects if o.name not in before]
    obstacles = layout.obstacles()
    for o in extra:
        assert o.support == "floor" and all(r.distance_to(o.x, o.y) >= o.radius for r in obstacles)
    names = [o.name for o in out.objects]
    assert len(names) == len(set(names))


def test_a_90_degree_view_or_an_unknown_field_is_refused():
    with pytest.raises(ConfigError, match="fov_deg"):
        Randomization.from_dict({"fov_deg": [60, 90]})
    with pytest.raises(ConfigError, match="no field"):
        Randomization.from_dict({"sky_colour": [0, 1]})


def test_colour_temperature_runs_from_warm_to_cool():
    warm, cool = kelvin_rgb(2700), kelvin_rgb(7500)
    assert warm[0] > warm[2] and cool[2] > warm[2]


def test_only_train_dr_randomizes_and_its_ranges_are_the_specs():
    specs = {n: load_spec(n) for n in list_splits("v1")}
    assert [n for n, s in specs.items() if s.randomization is not None] == ["train-dr", "train-dr-blocked", "train-dr-drift", "train-dr-nudge", "train-dr-nudge-small", "train-mix"]
    dr, train = specs["train-dr"], specs["train"]
    assert dr.randomization == Randomization()  # the JSON spells out the documented defaults
    assert (dr.scene_families, dr.object_set, dr.layout_seeds, dr.sizes) == (
        train.scene_families, train.object_set, train.layout_seeds, train.sizes)


def test_generated_train_dr_tuples_vary_their_view_and_look(tmp_path):
    from scod_bench.generation.generate import GenerateRequest, generate_split

    out = tmp_path / "dr"
    generate_split(GenerateRequest(load_spec("train-dr"), "custom", 3, out), progress=False)
    import pyarrow.parquet as pq

    t = pq.read_table(next((out / "data").glob("*.parquet"))).to_pydict()
    assert all(35.0 <= f <= 60.0 for f in t["fov_deg"]) and len(set(t["fov_deg"])) == 3
    assert set(t["palette"]) == {"randomized"}
    ident = t["outcome"].index(0)  # without a base drift, free space is one frame shown twice
    assert t["obs1"][ident] == t["obs2"][ident]
    assert json.loads((out / "manifest.json").read_text())["split"] == "train-dr"


def test_a_home_never_gets_more_point_lights_than_sapien_renders():
    big = build_layout(SceneConfig("apartment", 11))  # 6 rooms: 18 lights asked for
    assert len(big.rooms) == 6
    for seed in range(20):
        out, _ = randomize_layout(big, Randomization(lights_per_room=(3, 3)), np.random.default_rng(seed))
        assert len(out.lighting.room_lights) == min(10, 3 * len(big.rooms)) == len(out.lighting.room_light_colors)
