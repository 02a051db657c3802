"""Immovable-object map: the oracle finds the wall, the files agree with the plot, the truth is geometric."""

import csv
import json

import cv2
import pytest

from scod_bench.sim.scripted import scripted_home
from scod_bench.tools.immovable_map import (
    MapConfig,
    auroc,
    candidate_poses,
    oracle,
    position_means,
    run_map,
    swept_hits_immovable,
    write_map,
)

NEAR_WALL, OPEN = (2.0, 2.0, 0.1), (4.5, 1.0, 0.0)


@pytest.fixture(scope="module")
def walled():
    return scripted_home(wall_beside_arm=True)


@pytest.fixture(scope="module")
def points(walled):
    from scod_bench.sim.session import SimSession

    s = SimSession(walled)
    try:
        yield run_map(s, walled, MapConfig(experiments=4), oracle, poses=[NEAR_WALL, OPEN], progress=False)
    finally:
        s.close()


def test_oracle_map_is_high_next_to_the_wall_and_low_in_the_open(points):
    near, open_ = points
    assert near.n == open_.n == 4
    assert near.p_different >= 0.5
    assert open_.p_different == 0.0
    assert near.truth and not open_.truth


def test_csv_json_and_plot_carry_the_same_values(points, walled, tmp_path):
    score = write_map(tmp_path, walled, points, {"scene": "scripted-wall", "predictor": "oracle"})
    with open(tmp_path / "map.csv") as f:
        table = list(csv.DictReader(f))
    assert [float(r["p_different"]) for r in table] == [p.p_different for p in points]
    plotted = position_means(points)
    assert [(x, y, v) for x, y, v in plotted] == [(float(r["x"]), float(r["y"]), float(r["p_different"]))
                                                  for r in sorted(table, key=lambda r: (float(r["x"]), float(r["y"])))]
    doc = json.loads((tmp_path / "map.json").read_text())
    assert doc["score"] == score and score["auroc"] == 1.0
    assert cv2.imread(str(tmp_path / "map.png")) is not None


def test_grid_poses_are_free_and_inside_the_room(walled):
    poses = candidate_poses(walled, MapConfig(grid_step=0.5, headings=4))
    assert poses
    for x, y, _ in poses:
        assert walled.room_of(x, y) is not None
        assert all(r.distance_to(x, y) > 0.36 for r in walled.obstacles())


def test_truth_is_geometric_reach_of_the_sweep(walled):
    assert swept_hits_immovable(walled, NEAR_WALL, [(0.0, 0.3)])  # sweeping left meets the short wall
    assert not swept_hits_immovable(walled, NEAR_WALL, [(-0.3, 0.0)])  # sweeping right meets nothing
    assert not swept_hits_immovable(walled, OPEN, [(-0.4, 0.4)])


def test_auroc_counts_ties_as_half_and_needs_both_classes():
    assert auroc([0.9, 0.1], [True, False]) == 1.0
    assert auroc([0.5, 0.5], [True, False]) == 0.5
    assert auroc([0.2, 0.3], [True, True]) is None


def test_map_cli_with_the_oracle_and_a_checkpoint_writes_one_map_each_from_the_same_poses(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    ckpt = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints" / "naive.pt"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "map", "--scene-family", "apartment",
                        "--scene-seed", "0", "--grid", "3.0", "--headings", "1", "--experiments", "1", "--oracle",
                        "--checkpoint", str(ckpt), "--out", str(tmp_path / "m")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    tables = {}
    for name in ("oracle", "naive"):
        with open(tmp_path / "m" / name / "map.csv") as f:
            tables[name] = list(csv.DictReader(f))
        assert (tmp_path / "m" / name / "map.png").read_bytes()[:4] == b"\x89PNG"
        assert f"{name}" in r.stdout
    key = ("x", "y", "yaw", "truth_immovable_in_reach")
    assert tables["oracle"] and [[row[k] for k in key] for row in tables["oracle"]] == \
        [[row[k] for k in key] for row in tables["naive"]]
