"""The scod-bench CLI in real subprocesses: outputs, determinism, and clear errors."""

import json
import os
import subprocess
import sys

import cv2
import pytest

FILES = ("obs1.png", "obs2.png", "mask1.png", "mask2.png", "meta.json")


def run_cli(*args, env=None, timeout=300):
    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=e)




def test_same_seed_in_two_processes_gives_byte_identical_files(tmp_path):
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        r = run_cli("experiment", "--scene-seed", "1", "--seed", "4", "--out", out)
        assert r.returncode == 0, r.stderr
    for name in FILES:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    meta = json.loads((outs[0] / "meta.json").read_text())
    assert meta["outcome"] in ("identical", "different", "moved")
    assert {"max_joint_diff", "changed_pixel_fraction", "objects"} <= set(meta["diagnostics"])


def test_fov_90_and_resolution_256_are_honoured(tmp_path):
    out = tmp_path / "wide"
    r = run_cli("experiment", "--fov", "90", "--resolution", "256", "--situation", "open", "--out", out)
    assert r.returncode == 0, r.stderr
    assert cv2.imread(str(out / "obs1.png")).shape == (256, 256, 3)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["fov_deg"] == 90.0 and meta["resolution"] == 256


@pytest.mark.parametrize("args, needle", [
    (["--scene-family", "castle"], "unknown scene family 'castle'"),
    (["--fov", "170"], "field of view 170.0 deg is outside"),
    (["--resolution", "100"], "resolution 100 is not supported"),
    (["--dofs", "knee"], "unknown DOF 'knee'"),
    (["--object-set", "set-q"], "unknown object set 'set-q'"),
])
def test_bad_input_gives_one_line_error_and_no_output(tmp_path, args, needle):
    out = tmp_path / "x"
    r = run_cli("experiment", *args, "--out", out)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and needle in lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_missing_vulkan_driver_names_the_fix_and_writes_nothing(tmp_path):
    out = tmp_path / "x"
    r = run_cli("experiment", "--out", out, env={"VK_ICD_FILENAMES": str(tmp_path / "none.json")})
    assert r.returncode == 2
    assert "mesa-vulkan-drivers" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_existing_output_directory_is_refused(tmp_path):
    out = tmp_path / "x"
    out.mkdir()
    r = run_cli("experiment", "--out", out)
    assert r.returncode == 2 and "already exists" in r.stderr


def test_procedural_command_writes_a_tuple(tmp_path):
    out = tmp_path / "p"
    r = run_cli("procedural", "--outcome", "moved", "--seed", "2", "--out", out)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "meta.json").read_text())["outcome"] == "moved"


def test_doctor_reports_the_vulkan_device_and_succeeds_here():
    r = run_cli("doctor")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "vulkan device" in r.stdout and "generation possible  yes" in r.stdout


def test_examples_writes_one_unambiguous_experiment_per_outcome_and_reuses_them(tmp_path):
    out = tmp_path / "demo"
    r = run_cli("examples", "--out", out, timeout=600)
    assert r.returncode == 0, r.stderr
    for outcome in ("identical", "different", "moved"):
        meta = json.loads((out / outcome / "meta.json").read_text())
        assert meta["outcome"] == outcome and not meta["ambiguous"]
    stamp = (out / "moved" / "meta.json").stat().st_mtime_ns
    r = run_cli("examples", "--out", out)
    assert r.returncode == 0 and "reusing" in r.stderr
    assert (out / "moved" / "meta.json").stat().st_mtime_ns == stamp


@pytest.mark.parametrize("command", ["train", "predict"])
def test_model_help_names_every_registered_model(command):
    from scod_bench.models import list_models

    r = run_cli(command, "--help")
    assert r.returncode == 0, r.stderr
    flat = " ".join(r.stdout.split())
    assert all(f"{name}," in flat or f"{name})" in flat for name in list_models())
