"""Split specs: every v1 split loads; the per-index plan is pure and stratified."""

import collections
import json

import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.core.spec_paths import splits_dir
from scod_bench.core.split_roles import splits_with_role
from scod_bench.generation.splits import list_splits, list_variants, load_spec, plan_tuple, target_outcome

V1 = {"training": ["train", "train-dr", "train-dr-blocked", "train-dr-drift", "train-dr-nudge", "train-dr-nudge-small",
                   "train-mix"],
      "validation": ["val"],
      "test": ["test-id", "test-gen", "test-gen-scene", "test-gen-object", "test-gen-fov"]}
"""v1's splits by role, test splits in table order (what the specs must say)."""


def test_all_v1_splits_exist_and_load():
    assert sorted(list_splits("v1")) == sorted(sum(V1.values(), []))
    for name in list_splits("v1"):
        spec = load_spec(name)
        assert spec.sizes["mini"] < spec.sizes["full"]


def test_generalization_splits_change_exactly_their_factor():
    base = load_spec("test-id")
    scene, obj, fov = load_spec("test-gen-scene"), load_spec("test-gen-object"), load_spec("test-gen-fov")
    assert set(scene.scene_families).isdisjoint(base.scene_families) and scene.object_set == base.object_set
    assert obj.object_set != base.object_set and obj.scene_families == base.scene_families
    assert fov.fov_deg == 90 and fov.object_set == base.object_set and fov.scene_families == base.scene_families


def test_every_v1_spec_states_the_role_of_its_split():
    for role, names in V1.items():
        assert list(splits_with_role(role)) == names


def test_every_test_split_holds_out_its_layouts_from_every_training_and_validation_split():
    for test in splits_with_role("test"):
        t = load_spec(test)
        for seen in (*splits_with_role("training"), *splits_with_role("validation")):
            s = load_spec(seen)
            if set(s.scene_families) & set(t.scene_families):
                assert s.layout_seeds[1] <= t.layout_seeds[0] or t.layout_seeds[1] <= s.layout_seeds[0], (test, seen)


def test_targets_are_balanced_in_every_prefix():
    spec = load_spec("test-id")
    counts = collections.Counter()
    for i in range(300):
        counts[target_outcome(spec, i)] += 1
        assert max(counts.values()) - min(counts.get(o, 0) for o in ("identical", "different", "moved")) <= 1


def test_plan_depends_only_on_the_index():
    spec = load_spec("val")
    assert plan_tuple(spec, 17) == plan_tuple(spec, 17)
    assert plan_tuple(spec, 17).tuple_id == "v1/val/000017"
    assert plan_tuple(spec, 0).scene_seed == plan_tuple(spec, spec.tuples_per_scene - 1).scene_seed


def test_unknown_split_and_bad_size_name_the_choices():
    with pytest.raises(ConfigError, match="known: .*test-id"):
        load_spec("test-unicorn")
    with pytest.raises(ConfigError, match="mini"):
        load_spec("val").size("huge")


def test_the_256_variant_renders_every_v1_split_with_the_same_plans_and_seeds():
    assert list_variants("v1") == ["res256"]
    for name in list_splits("v1"):
        base, hi = load_spec(name, "v1"), load_spec(name, "v1+res256")
        assert (base.resolution, hi.resolution) == (128, 256) and hi.data_version == "v1+res256"
        assert hi.fov_deg == base.fov_deg and hi.sizes == base.sizes
        for i in (0, 7, 123):
            a, b = plan_tuple(base, i), plan_tuple(hi, i)
            assert (a.family, a.scene_seed, a.target) == (b.family, b.scene_seed, b.target)
            assert a.attempt_seed(base, 3) == b.attempt_seed(hi, 3)
            assert b.tuple_id == f"v1+res256/{name}/{i:06d}"


def test_an_unknown_or_empty_variant_names_the_known_ones():
    with pytest.raises(ConfigError, match=r"unknown variant 'res512'.*v1\+res256"):
        load_spec("test-id", "v1+res512")
    with pytest.raises(ConfigError, match="names no variant"):
        load_spec("test-id", "v1+")


@pytest.mark.parametrize("split, field, value", [("val", "base_drift", {"base_pos_m": [0.0001, 0.001]}),
                                                 ("val", "blocked_change", {"share": 0.5}),
                                                 ("test-id", "object_nudge", {"share": 0.5})])
def test_an_sc_experiment_split_refuses_a_procedural_only_change(tmp_path, monkeypatch, split, field, value):
    src = json.loads((splits_dir() / "v1" / f"{split}.json").read_text())
    (tmp_path / "v1").mkdir()
    (tmp_path / "v1" / f"{split}.json").write_text(json.dumps(dict(src, **{field: value})))
    monkeypatch.setenv("SCOD_SPLITS_DIR", str(tmp_path))
    with pytest.raises(ConfigError, match=f"{field} applies to procedural splits only"):
        load_spec(split)


def test_the_datasheet_describes_each_split_once_as_its_spec_says():
    text = (splits_dir().parent / "DATASHEET.md").read_text()
    rows = {ln.split("`")[1]: [c.strip() for c in ln.split("|")[1:-1]] for ln in text.splitlines()
            if ln.startswith("| `") and ln.count("|") == 10}
    assert sorted(rows) == sorted(list_splits("v1"))
    for name, (_, role, families, seeds, _, objects, fov, mini, full) in rows.items():
        spec, raw = load_spec(name), json.loads((splits_dir() / "v1" / f"{name}.json").read_text())
        assert role == raw["role"] and families == ", ".join(spec.scene_families), name
        assert seeds == f"{spec.layout_seeds[0]}–{spec.layout_seeds[1] - 1}" and objects == spec.object_set, name
        assert (mini, full) == (f"{spec.sizes['mini']:,}", f"{spec.sizes['full']:,}"), name
        assert fov.startswith(f"{spec.fov_deg:g}°") or "per tuple" in fov, name
