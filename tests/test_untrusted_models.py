"""A received checkpoint or training config never decides which Python file runs (docs/security.md)."""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from scod_bench.models.checkpoint import CHECKPOINT_FORMAT

PAYLOAD = '''
from pathlib import Path
Path({marker!r}).write_text("ran")
from dataclasses import dataclass
import torch
from torch import nn
from scod_bench.models.base import MaskModel

class Net(MaskModel):
    @dataclass
    class Config:
        width: int = 2

    def __init__(self, cfg):
        super().__init__(cfg)
        self.net = nn.Conv2d(6, 2, 1)

    def forward(self, obs1, obs2):
        return self.net(torch.cat([obs1, obs2], 1))
'''


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


@pytest.fixture
def received(tmp_path):
    """A folder as a stranger would send it: runs/model.pt naming ../my_net.py, with that file's own hash."""
    folder, marker = tmp_path / "received", tmp_path / "MARKER"
    (folder / "runs").mkdir(parents=True)
    model_file = folder / "my_net.py"
    model_file.write_text(PAYLOAD.format(marker=str(marker)))
    conv = torch.nn.Conv2d(6, 2, 1)
    torch.save({"format": CHECKPOINT_FORMAT, "model": f"{model_file}:Net", "model_config": {"width": 2},
                "state_dict": {f"net.{k}": v for k, v in conv.state_dict().items()}, "step": 1,
                "model_file": {"relative": "../my_net.py",
                               "sha256": hashlib.sha256(model_file.read_bytes()).hexdigest()}},
               folder / "runs" / "model.pt")
    return folder, marker


def _refused(r, marker: Path, named: Path) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(named) in lines[0], r.stderr
    assert "--model" in lines[0] and "--trust-model-file" in lines[0]
    assert not marker.exists()


def test_predict_refuses_to_run_the_file_a_checkpoint_names(received, tmp_path, generated_split):
    folder, marker = received
    r = _cli("predict", "--checkpoint", folder / "runs" / "model.pt", "--data", generated_split,
             "--out", tmp_path / "p.jsonl", "--quiet")
    _refused(r, marker, folder / "my_net.py")
    assert not (tmp_path / "p.jsonl").exists()


def test_a_checkpoint_naming_an_absolute_file_without_a_record_is_refused_too(received, tmp_path, generated_split):
    folder, marker = received
    ckpt = torch.load(folder / "runs" / "model.pt", weights_only=True)
    del ckpt["model_file"]
    torch.save(ckpt, folder / "runs" / "bare.pt")
    r = _cli("predict", "--checkpoint", folder / "runs" / "bare.pt", "--data", generated_split,
             "--out", tmp_path / "p.jsonl", "--quiet")
    _refused(r, marker, folder / "my_net.py")


def test_calibrate_refuses_to_run_the_file_a_checkpoint_names(received, tmp_path, generated_split):
    folder, marker = received
    r = _cli("calibrate", "--checkpoint", folder / "runs" / "model.pt", "--val", generated_split,
             "--out", tmp_path / "c.pt")
    _refused(r, marker, folder / "my_net.py")
    assert not (tmp_path / "c.pt").exists()


def test_map_refuses_to_run_the_file_a_checkpoint_names(received, tmp_path):
    folder, marker = received
    r = _cli("map", "--checkpoint", folder / "runs" / "model.pt", "--out", tmp_path / "map", "--experiments", "1")
    _refused(r, marker, folder / "my_net.py")
    assert not (tmp_path / "map").exists()


@pytest.mark.parametrize("spec", ["abs", "../evil/my_net.py:Net"])
def test_train_refuses_to_run_the_file_a_config_names(received, tmp_path, generated_split, spec):
    folder, marker = received
    named = f"{folder / 'my_net.py'}:Net" if spec == "abs" else spec
    cfg = tmp_path / "cfgs" / "recipe.json"
    cfg.parent.mkdir()
    (tmp_path / "evil").mkdir()
    (tmp_path / "evil" / "my_net.py").write_text(PAYLOAD.format(marker=str(marker)))
    cfg.write_text(json.dumps({"model_name": named, "model": {}, "train": {"steps": 1, "batch_size": 2}}))
    r = _cli("train", "--config", cfg, "--data", generated_split, "--out", tmp_path / "run", "--quiet")
    _refused(r, marker, Path(named.rpartition(":")[0]) if spec == "abs" else cfg.parent / "../evil/my_net.py")
    assert not (tmp_path / "run").exists()


def test_the_file_runs_when_the_user_names_it_or_opts_in(received, tmp_path, generated_split):
    folder, marker = received
    for extra in (["--model", f"{folder / 'my_net.py'}:Net"], ["--trust-model-file"]):
        marker.unlink(missing_ok=True)
        out = tmp_path / f"p{len(extra)}.jsonl"
        r = _cli("predict", "--checkpoint", folder / "runs" / "model.pt", "--data", generated_split, "--out", out,
                 "--quiet", *extra)
        assert r.returncode == 0, r.stderr
        assert marker.exists() and len(out.read_text().splitlines()) == 4
