"""Property tests of what strangers send to train, predict, curves and publish: a mutated training config,
checkpoint, run record or source manifest, and any text as a command-line number, either works or is refused
with the module's own one-line error; publish never writes outside its mirror. Derandomized."""

import argparse
import copy
import json
import shutil
from pathlib import Path

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from scod_bench.cli.common import finite, whole
from scod_bench.core.errors import ScodError
from scod_bench.data.publish import PublishError, PublishRequest, publish_split
from scod_bench.models import build_model
from scod_bench.models.checkpoint import load_model, model_checkpoint
from scod_bench.models.diff_unet import DiffUNet
from scod_bench.models.train import TrainConfig, _log_lines, make_train_config
from scod_bench.tools.learning_curves import read_run

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, database=None)
FEW = settings(max_examples=40, deadline=None, derandomize=True, database=None)

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12) | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids, max_size=3),
    max_leaves=8)
TRAIN = {"steps": 2, "batch_size": 2, "lr": 1e-3, "scheduler": "restarts", "cycle_steps": 2, "plateau_gain": 0.01,
         "grad_clip": 1.0, "photometric": 0.5, "hflip": True, "threads": 1}


def _one_line(exc: BaseException) -> None:
    assert str(exc).strip() and "\n" not in str(exc), repr(exc)


@given(st.sampled_from(sorted(f.name for f in __import__("dataclasses").fields(TrainConfig))), json_values)
@PROPERTY
def test_a_mutated_training_config_is_a_config_or_one_line(field, value):
    try:
        cfg = make_train_config(DiffUNet, dict(TRAIN, **{field: value}))
    except ScodError as exc:
        _one_line(exc)
        return
    assert isinstance(cfg, TrainConfig)
    assert cfg.steps >= 1 and cfg.batch_size >= 1 and cfg.lr >= 0 and (cfg.grad_clip is None or cfg.grad_clip > 0)


@pytest.fixture(scope="module")
def checkpoint_doc():
    return model_checkpoint("diff-unet-small", build_model("diff-unet-small", {"width": 4}), 3)


@given(st.sampled_from(["model", "model_config", "state_dict", "postprocess", "tta", "step", "model_file"]),
       json_values)
@FEW
def test_a_checkpoint_with_mutated_metadata_loads_or_is_one_line(tmp_path_factory, checkpoint_doc, key, value):
    doc = dict(checkpoint_doc, **{key: value})
    path = tmp_path_factory.mktemp("ckpt") / "model.pt"
    torch.save(doc, path)
    try:
        model, _ = load_model(None, path)
    except ScodError as exc:
        _one_line(exc)
        return
    assert sum(p.numel() for p in model.parameters()) > 0


RUN = {"train": {"batch_size": 8}, "selected": {"step": 2, "select_on": "movable_iou", "score": 0.5},
       "val": "/data/1000/val"}
LINES = [{"step": 1, "loss": 0.5, "lr": 1e-3}, {"step": 2, "val": {"movable_iou": 0.4}, "score": 1.3}]


@given(st.integers(0, 2), st.sampled_from(["step", "loss", "val", "score", "train", "selected", "line"]), json_values)
@PROPERTY
def test_a_mutated_run_record_draws_or_is_one_line(tmp_path_factory, which, key, value):
    d = tmp_path_factory.mktemp("run")
    run, lines = copy.deepcopy(RUN), copy.deepcopy(LINES)
    if which == 2 or key in ("train", "selected"):
        run[key if key in ("train", "selected") else "val"] = value
    elif key == "line":
        lines[which] = value
    else:
        lines[which][key] = value
    (d / "run.json").write_text(json.dumps(run, allow_nan=True))
    (d / "metrics.jsonl").write_text("".join(json.dumps(x, allow_nan=True) + "\n" for x in lines))
    for read in (read_run, _log_lines):
        try:
            read(d)
        except ScodError as exc:
            _one_line(exc)


@pytest.fixture(scope="module")
def source_split(generated_split, tmp_path_factory):
    copy_dir = tmp_path_factory.mktemp("src") / "split"
    shutil.copytree(generated_split, copy_dir)
    return copy_dir, json.loads((copy_dir / "manifest.json").read_text())


@given(st.sampled_from(["version", "split", "size_name", "files", "dataset"]),
       json_values | st.sampled_from(["../../x", "/abs", "v1/../..", "..", "v1+res256", "test-gen", "a\\b"]))
@FEW
def test_publish_of_a_mutated_manifest_stays_inside_its_mirror_or_is_one_line(tmp_path_factory, source_split, key,
                                                                            value):
    src, manifest = source_split
    base = tmp_path_factory.mktemp("pub")
    split = base / "sub" / "split"
    shutil.copytree(src, split)
    (split / "manifest.json").write_text(json.dumps(dict(manifest, **{key: value}), allow_nan=True))
    mirror = base / "sub" / "mirror"
    try:
        where = Path(publish_split(PublishRequest(split, str(mirror))))
    except ScodError as exc:
        _one_line(exc)
        where = None
    outside = [p for p in base.rglob("*") if not (p.is_relative_to(split) or p.is_relative_to(mirror))
               and p not in (base / "sub",)]
    assert not outside, outside
    if where is not None:
        assert where.resolve().is_relative_to(mirror.resolve())


@given(st.text(max_size=12))
@PROPERTY
def test_any_text_as_a_command_line_number_is_a_number_in_range_or_refused(text):
    for parse, check in ((whole(1, 100), lambda n: isinstance(n, int) and 1 <= n <= 100),
                         (finite(0.0, 10.0), lambda x: 0.0 < x <= 10.0)):
        try:
            value = parse(text)
        except argparse.ArgumentTypeError as exc:
            _one_line(exc)
            continue
        assert check(value), (text, value)
