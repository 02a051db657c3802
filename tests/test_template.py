"""The scaffold of a new architecture (``scod-bench new-model``) and its checkpoints; the whole path from it to
a leaderboard entry runs in test_compare_your_architecture.py."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.models.template import write_template

REPO = Path(__file__).resolve().parents[1]


def _cli(*args, cwd=None):
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)], capture_output=True, text=True,
                       timeout=600, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return r


def test_the_template_refuses_a_bad_name_and_never_overwrites(tmp_path):
    with pytest.raises(ConfigError, match="lower-case"):
        write_template("My Net", tmp_path)
    write_template("my-net", tmp_path)
    with pytest.raises(ConfigError, match="already exist"):
        write_template("my-net", tmp_path)


def test_a_config_may_name_its_file_model_relative_to_itself_and_agree_with_model(tmp_path):
    from scod_bench.models.train import config_model

    write_template("tiny-net", tmp_path / "tiny")
    cfg = tmp_path / "tiny" / "tiny_net.json"
    cfg.write_text(json.dumps(dict(json.loads(cfg.read_text()), model_name="tiny_net.py:TinyNet")))
    with pytest.raises(ConfigError, match="asks to run the Python file .*tiny_net.py.*--trust-model-file"):
        config_model(cfg, None)  # a config is data: the file it names runs only when the user says so
    named = config_model(cfg, None, trust_model_file=True)
    assert Path(named.rpartition(":")[0]).resolve() == (tmp_path / "tiny" / "tiny_net.py").resolve()
    assert config_model(cfg, f"{tmp_path}/tiny/../tiny/tiny_net.py:TinyNet")  # the same file, spelt otherwise
    recipe = REPO / "baselines" / "configs" / "raft-small-diff-mix.json"
    with pytest.raises(ConfigError, match="set the config's model_name to"):
        config_model(recipe, f"{tmp_path}/tiny/tiny_net.py:TinyNet")


def test_a_checkpoint_of_a_moved_model_file_loads_with_model_pointing_where_it_is_now(tmp_path, generated_split):
    import shutil

    from scod_bench.models.checkpoint import load_model

    write_template("tiny-net", tmp_path / "tiny")
    cfg = json.loads((tmp_path / "tiny" / "tiny_net.json").read_text())
    cfg["train"].update(steps=1, batch_size=2, val_every=0, threads=1)
    (tmp_path / "tiny" / "tiny_net.json").write_text(json.dumps(cfg))
    _cli("train", "--model", f"{tmp_path / 'tiny' / 'tiny_net.py'}:TinyNet", "--config", tmp_path / "tiny" / "tiny_net.json",
         "--data", generated_split, "--out", tmp_path / "run", "--quiet")
    shutil.move(tmp_path / "tiny", tmp_path / "moved")
    with pytest.raises(ConfigError, match="is not there any more; pass --model PATH/TO/FILE.py:TinyNet"):
        load_model(None, tmp_path / "run" / "model.pt", trust_model_file=True)
    model, _ = load_model(f"{tmp_path / 'moved' / 'tiny_net.py'}:TinyNet", tmp_path / "run" / "model.pt")
    assert sum(p.numel() for p in model.parameters()) > 0


def test_the_scaffold_readme_names_no_path_that_exists_only_in_a_clone_of_the_repository(tmp_path):
    write_template("tiny-net", tmp_path / "tiny")
    commands = [ln for ln in (tmp_path / "tiny" / "README.md").read_text().splitlines() if ln.startswith("scod-bench")]
    assert commands and not any("baselines/" in ln for ln in commands)


def _train_tiny(tmp_path: Path, split: Path, out: Path) -> None:
    write_template("tiny-net", tmp_path / "tiny")
    cfg = json.loads((tmp_path / "tiny" / "tiny_net.json").read_text())
    cfg["train"].update(steps=1, batch_size=2, val_every=0, threads=1)
    (tmp_path / "tiny" / "tiny_net.json").write_text(json.dumps(cfg))
    _cli("train", "--model", f"{tmp_path / 'tiny' / 'tiny_net.py'}:TinyNet", "--config",
         tmp_path / "tiny" / "tiny_net.json", "--data", split, "--out", out, "--quiet")


def test_a_trusted_folder_holding_a_model_file_and_its_run_predicts_after_it_moves(tmp_path, generated_split):
    import shutil

    _train_tiny(tmp_path, generated_split, tmp_path / "tiny" / "runs" / "first")
    shutil.move(tmp_path / "tiny", tmp_path / "elsewhere")
    r = _cli("predict", "--checkpoint", tmp_path / "elsewhere" / "runs" / "first" / "model.pt", "--data",
             generated_split, "--out", tmp_path / "p.jsonl", "--quiet", "--trust-model-file")
    assert str(tmp_path / "elsewhere" / "tiny_net.py") in r.stdout
    assert len((tmp_path / "p.jsonl").read_text().splitlines()) == 4


def test_a_model_file_edited_after_training_is_named_rather_than_loaded_silently(tmp_path, generated_split):
    from scod_bench.models.checkpoint import load_model

    _train_tiny(tmp_path, generated_split, tmp_path / "run")
    model_file = tmp_path / "tiny" / "tiny_net.py"
    model_file.write_text(model_file.read_text() + "\n# edited\n")
    with pytest.raises(ConfigError, match="has changed since checkpoint .* was saved"):
        load_model(None, tmp_path / "run" / "model.pt", trust_model_file=True)
    assert load_model(f"{model_file}:TinyNet", tmp_path / "run" / "model.pt")[0] is not None
