"""``scod-bench curves``: learning curves drawn from real run records."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.core.errors import ScodError
from scod_bench.models.train import TrainRequest, train
from scod_bench.tools.learning_curves import draw, read_run, until

RUNS = Path(__file__).resolve().parents[1] / "baselines" / "runs"
SHIPPED = ["raft-small-diff-mix", "diff-unet-small-outcome-mix", "flownet-s-small-diff-mix"]


def test_a_run_record_gives_its_loss_validation_passes_and_samples():
    run = read_run(RUNS / "raft-small-diff-mix")
    assert run.batch_size == 8 and run.samples == 132_000
    assert run.loss[0][0] == 25 and len(run.val) == 11
    assert run.val[-1][1]["movable_iou"] == pytest.approx(0.805, abs=5e-4)
    assert run.val_split == "mini12/val"


def test_the_selected_pass_of_a_finished_run_is_read_from_run_json(tmp_path, generated_split):
    over = {"steps": 2, "batch_size": 2, "val_every": 1, "log_every": 1}
    train(TrainRequest("diff-unet-small", generated_split, tmp_path / "run", val=generated_split,
                       train_overrides=over), progress=False)
    run = read_run(tmp_path / "run")
    assert [s for s, _ in run.val] == [1, 2] and all("score" in v for _, v in run.val)
    assert run.selected == json.loads((tmp_path / "run" / "run.json").read_text())["selected"]["step"]


def test_the_same_records_draw_the_same_svg_bytes(tmp_path):
    runs = [read_run(RUNS / name) for name in SHIPPED]
    a, b = draw(runs, tmp_path / "a.svg"), draw(runs, tmp_path / "b.svg")
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    assert all(name in text for name in SHIPPED) and "movable IoU" in text


def test_a_run_cut_at_a_sample_count_keeps_the_steps_up_to_it_and_drops_a_later_selected_pass():
    run = read_run(RUNS / "raft-small-diff-refine-mix")
    cut = until(run, 40_000)
    assert cut.samples == 40_000 and [s for s, _ in cut.val] == [0, 1_000, 2_000, 3_000, 4_000, 5_000]
    assert run.selected == 10_000 and cut.selected is None and until(run, 80_000).selected == 10_000
    assert until(run, run.samples) == run


def test_a_directory_without_a_run_record_is_named_in_one_line(tmp_path):
    with pytest.raises(ScodError, match="is not a training run directory \\(no run.json\\)"):
        read_run(tmp_path)


def test_the_command_refuses_an_unknown_metric_and_writes_nothing(tmp_path):
    out = tmp_path / "c.svg"
    res = subprocess.run([sys.executable, "-m", "scod_bench.cli", "curves", str(RUNS / SHIPPED[0]), "--out", str(out),
                          "--metric", "iou"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "--metric 'iou' is not one of" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not out.exists()


def test_a_validation_pass_records_each_size_bin_and_the_curves_draw_one(tmp_path, generated_split):
    from scod_bench.evaluation.evaluate import SIZE_BIN_NAMES, load_ground_truth, moved_sizes, size_bins

    over = {"steps": 1, "batch_size": 2, "val_every": 1, "log_every": 1}
    train(TrainRequest("diff-unet-small", generated_split, tmp_path / "run", val=generated_split,
                       train_overrides=over), progress=False)
    val = [json.loads(x)["val"] for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines() if '"val"' in x]
    gt = load_ground_truth(generated_split)
    for name, in_bin in size_bins(moved_sizes(gt), gt.truth):
        value = val[0][f"movable_iou_{name}"]
        assert (value is None) == (not in_bin.any()) and (value is None or 0.0 <= value <= 1.0)
    filled = next(b for b in SIZE_BIN_NAMES if val[0][f"movable_iou_{b}"] is not None)
    svg = draw([read_run(tmp_path / "run")], tmp_path / "bin.svg", metric=f"movable_iou_{filled}").read_text()
    assert f"movable IoU, {filled.replace('-', '–')} objects" in svg
