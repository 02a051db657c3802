"""baselines/checkpoints/index.json is the one statement of each shipped baseline: the files, the models, the
checkpoints README, the recipes and the leaderboard all agree with it."""

import hashlib
import json
import re
from pathlib import Path

import pytest

from scod_bench.core.errors import ScodError
from scod_bench.models import _BUILTIN_MODULES, list_models
from scod_bench.models.shipped import read_index

REPO = Path(__file__).resolve().parents[1]
FOLDER = REPO / "baselines" / "checkpoints"
INDEX = read_index(FOLDER)


def test_every_shipped_file_is_indexed_with_its_size_and_sha256():
    assert sorted(r.file for r in INDEX) == sorted(p.name for p in FOLDER.glob("*.pt"))
    for r in INDEX:
        data = (FOLDER / r.file).read_bytes()
        assert (len(data), hashlib.sha256(data).hexdigest()) == (r.bytes, r.sha256), r.file


@pytest.mark.parametrize("record", INDEX, ids=lambda r: r.file)
def test_each_checkpoint_loads_as_its_indexed_model_with_its_parameter_count(record):
    from scod_bench.models.checkpoint import load_model

    model, name = load_model(None, FOLDER / record.file)
    assert name == record.model
    assert sum(p.numel() for p in model.parameters()) == record.parameters


def test_each_recipe_named_in_the_index_trains_the_indexed_model():
    for r in INDEX:
        assert r.config is not None and (REPO / r.config).is_file(), r.file
        named = json.loads((REPO / r.config).read_text()).get("model_name")
        assert named in (None, r.model), (r.file, named)


def test_the_checkpoints_readme_lists_each_indexed_file_with_its_size_and_hash():
    rows = [ln for ln in (FOLDER / "README.md").read_text().splitlines() if re.match(r"\| `[^`]+\.pt` \|", ln)]
    assert sorted(re.match(r"\| `([^`]+)`", ln).group(1) for ln in rows) == sorted(r.file for r in INDEX)
    for r in INDEX:
        row = next(ln for ln in rows if ln.startswith(f"| `{r.file}` |"))
        assert f"| {r.bytes:,} |" in row and f"`{r.sha256[:8]}…`" in row, r.file


def test_each_indexed_baseline_has_its_entries_on_the_full_test_splits_of_the_current_release():
    board = json.loads((REPO / "leaderboard" / "leaderboard.json").read_text())
    for r in INDEX:
        mine = [e for e in board["entries"] if e["method"]["name"] == r.leaderboard_name
                and e["dataset"]["size_name"] == "full" and e.get("release") == "v1 r2" and not e.get("ablation")]
        assert len({e["dataset"]["split"] for e in mine}) == 5, r.leaderboard_name
        assert all(tuple(e["training_data"]) == r.training_data for e in mine), r.leaderboard_name


def test_every_module_that_registers_a_model_is_loaded_by_the_registry():
    source = REPO / "scod_bench" / "models"
    registering = {p.stem for p in source.glob("*.py") if re.search(r"^@register_model\(", p.read_text(), re.M)}
    assert registering == set(_BUILTIN_MODULES)
    assert {r.model for r in INDEX} <= set(list_models())


def test_a_folder_without_an_index_is_named_with_the_fix(tmp_path):
    with pytest.raises(ScodError, match="index.json is missing: .* pass --checkpoints DIR"):
        read_index(tmp_path)
    (tmp_path / "index.json").write_text(json.dumps({"format": "scod-bench-checkpoint-index-1",
                                                     "checkpoints": [{"file": "../x.pt"}]}))
    with pytest.raises(ScodError, match="needs 'model' as str"):
        read_index(tmp_path)
