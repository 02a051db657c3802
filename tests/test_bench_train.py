"""bench/bench_train.py: the timing config it derives from a recipe, and how it reads a rate off a run."""

import json

from bench_scripts import load_bench

bench = load_bench("bench_train")


def test_the_timing_config_turns_off_checkpoints_and_validation_and_drops_fields_an_older_trainer_lacks(tmp_path):
    recipe = tmp_path / "r.json"
    recipe.write_text(json.dumps({"model_name": "raft-small-diff", "model": {"iters": 12},
                                  "train": {"steps": 16500, "val_every": 1500, "select_on": "movable_iou",
                                            "max_train_tuples": 8000, "cpu_bf16": True}}))
    doc = json.loads(bench.bench_config(recipe, tmp_path / "t.json", {"steps", "val_every", "log_every",
                                                                      "checkpoint_every", "max_train_tuples",
                                                                      "cpu_bf16"}, {"cpu_bf16": False}).read_text())
    assert doc["model"] == {"iters": 12} and doc["model_name"] == "raft-small-diff"
    assert doc["train"] == {"steps": 16500, "val_every": 0, "log_every": bench.LOG_EVERY,
                            "checkpoint_every": 10 ** 6, "max_train_tuples": None, "cpu_bf16": False}


def test_the_rate_leaves_out_the_warm_up_steps():
    lines = [{"step": s, "loss": 1.0, "elapsed_s": t} for s, t in ((5, 10.0), (10, 12.0), (15, 14.0), (20, 16.0))]
    lines.insert(2, {"step": 10, "val": {}})  # validation lines carry no time
    assert bench.rate(lines, batch=8, warmup=10) == 8 * 10 / 4.0


def test_the_loss_gap_compares_ten_step_means():
    assert bench.mean_abs_gap([1.0, 3.0, 2.0, 2.0], [2.0, 2.0, 1.0, 1.0]) == 0.5
