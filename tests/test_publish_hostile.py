"""``scod-bench publish`` with hostile manifests and mirrors: its target is built from validated names only,
no link is written through, and nothing is replaced without --overwrite (one line, exit 2, nothing lost)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from cli_errors import one_line


def cli(*args):
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture
def split(generated_split, tmp_path):
    copy = tmp_path / "split"
    shutil.copytree(generated_split, copy)
    return copy


def _edit_manifest(folder: Path, **fields) -> None:
    doc = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps(dict(doc, **fields)))


@pytest.mark.parametrize("field, value", [("split", "../../../victim"), ("split", "a/b"), ("version", "/abs"),
                                          ("version", "v1/../.."), ("split", "")])
def test_a_manifest_name_that_is_not_a_release_name_is_refused_and_writes_nothing(split, tmp_path, field, value):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("keep")
    _edit_manifest(split, **{field: value})
    one_line(cli("publish", split, "--to", tmp_path / "mirror" / "root"), f"names its {field}", "not a release name")
    assert (victim / "keep.txt").read_text() == "keep" and list(victim.iterdir()) == [victim / "keep.txt"]
    assert not (tmp_path / "mirror").exists() and not Path("/abs").exists()


@pytest.mark.parametrize("text, needle", [("{", "not readable JSON"), ("[]", "lists no files"),
                                          ('{"version": "v1"}', "lists no files")])
def test_a_malformed_manifest_is_one_line(split, tmp_path, text, needle):
    (split / "manifest.json").write_text(text)
    one_line(cli("publish", split, "--to", tmp_path / "mirror"), needle)
    assert not (tmp_path / "mirror").exists()


def test_a_symbolic_link_inside_the_mirror_is_refused_and_its_target_untouched(split, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "mirror").mkdir()
    (tmp_path / "mirror" / "v1").symlink_to(elsewhere)
    one_line(cli("publish", split, "--to", tmp_path / "mirror"), "is a symbolic link inside the mirror")
    assert not list(elsewhere.iterdir())


def test_a_folder_at_the_target_that_is_not_a_split_is_never_replaced(split, tmp_path):
    dest = tmp_path / "mirror" / "v1" / "mini" / "test-id"
    dest.mkdir(parents=True)
    (dest / "notes.txt").write_text("mine")
    one_line(cli("publish", split, "--to", tmp_path / "mirror", "--overwrite"), "is not a published split")
    assert [p.name for p in dest.iterdir()] == ["notes.txt"]


def test_another_split_at_the_target_is_replaced_only_with_overwrite(split, generated_split, tmp_path):
    mirror = tmp_path / "mirror"
    assert cli("publish", split, "--to", mirror).returncode == 0
    dest = mirror / "v1" / "mini" / "test-id"
    doc = json.loads((dest / "manifest.json").read_text())
    doc["files"] = doc["files"][:1]
    (dest / "manifest.json").write_text(json.dumps(doc))  # now another split
    one_line(cli("publish", split, "--to", mirror), "already holds a different split", "--overwrite")
    assert json.loads((dest / "manifest.json").read_text())["files"] == doc["files"]
    r = cli("publish", split, "--to", mirror, "--overwrite")
    assert r.returncode == 0, r.stderr
    assert (dest / "manifest.json").read_bytes() == (split / "manifest.json").read_bytes()
    assert sorted(p.name for p in dest.parent.iterdir()) == ["test-id"]  # nothing left aside
