"""``scod-bench verify``/``pin``: a split directory against a pinned release, and ``download --source generate``."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from scod_bench.core.png import decode_mask, decode_rgb, encode_png
from scod_bench.data.release import load_release
from scod_bench.data.verify import verify_split

SHARD = "data/test-id-00001-of-00002.parquet"


def cli(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def release(generated_split, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("release") / "release.json"
    r = cli("pin", str(generated_split), "--release", str(path))
    assert r.returncode == 0, r.stderr
    return path


@pytest.fixture
def copy(generated_split, tmp_path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(generated_split, out)
    return out


def _rewrite(shard: Path, row: int, column: str, change) -> None:
    """Rewrite ``shard`` with ``change(array) -> array`` applied to one decoded image of one row."""
    t = pq.read_table(str(shard))
    rows = t.to_pylist()
    decode = decode_mask if column.startswith("mask") else decode_rgb
    img = change(decode(rows[row][column]["bytes"]).copy())
    rows[row][column] = {"bytes": encode_png(img, bilevel=column.startswith("mask")), "path": None}
    pq.write_table(pa.Table.from_pylist(rows, schema=t.schema), str(shard))


def _flip_corner(mask):
    mask[0, 0] = ~mask[0, 0]
    return mask


def test_pin_records_every_shard_with_one_digest_line_per_row(release, generated_split):
    entry = load_release("v1", release)["splits"]["test-id"]["mini"]
    manifest = json.loads((generated_split / "manifest.json").read_text())
    assert [f["sha256"] for f in entry["files"]] == [f["sha256"] for f in manifest["files"]]
    assert entry["files"][1]["rows"][0].split(" ")[0] == "v1/test-id/000002"
    assert all(len(line.split(" ")) == 6 for f in entry["files"] for line in f["rows"])  # + outcome/mask pixels


def test_an_identical_copy_matches(release, copy):
    r = cli("verify", str(copy), "--release", str(release))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("matches v1 release: v1 mini test-id, 2 shard(s) byte-identical")


def test_one_changed_pixel_is_named_with_its_row_and_measured_against_a_reference(release, copy, generated_split):
    def bump(img):
        img[5, 7, 1] = (int(img[5, 7, 1]) + 9) % 256
        return img

    _rewrite(copy / SHARD, 1, "obs2", bump)
    r = cli("verify", str(copy), "--release", str(release), "--reference", str(generated_split))
    assert r.returncode == 3, r.stdout + r.stderr
    assert "other pixels" in r.stdout and "pixels differ (renderer-dependent) in 1 row(s): v1/test-id/000003" in r.stdout
    assert "1 channel value(s) in 1 row(s) differ, max |diff| 9" in r.stdout
    assert "labels differ" not in r.stdout


def test_a_changed_mask_pixel_means_not_the_release(release, copy):
    _rewrite(copy / SHARD, 0, "mask1", _flip_corner)
    report = verify_split(copy, release)
    assert report.verdict == "labels" and report.exit_code == 1
    assert report.rows_differing("labels") == ["v1/test-id/000002"] and not report.rows_differing("pixels")


def test_other_container_bytes_with_the_same_content_are_said_so(release, copy):
    t = pq.read_table(str(copy / SHARD))
    pq.write_table(t, str(copy / SHARD), compression="zstd")
    report = verify_split(copy, release)
    assert report.verdict == "content" and report.exit_code == 3
    assert report.lines()[0].startswith("same tuples, labels and pixels as the v1 release, other container bytes")


def test_a_flipped_byte_names_the_shard_and_fails(release, copy):
    shard = copy / SHARD
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    r = cli("verify", str(copy), "--release", str(release))
    assert r.returncode != 0
    assert f"{SHARD}: unreadable" in r.stdout or f"in 1 row(s)" in r.stdout


def test_a_missing_shard_is_not_the_release(release, copy):
    (copy / SHARD).unlink()
    report = verify_split(copy, release)
    assert report.exit_code == 1 and [s.status for s in report.shards] == ["identical", "missing"]


def test_an_unpinned_split_is_one_clear_error(release, copy):
    m = json.loads((copy / "manifest.json").read_text())
    (copy / "manifest.json").write_text(json.dumps(dict(m, size_name="full")))
    r = cli("verify", str(copy), "--release", str(release))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].endswith("pins no full test-id split (pinned: test-id/mini)")


@pytest.fixture(scope="module")
def prefix_split(tmp_path_factory) -> Path:
    """``generate --size 3`` of test-id in shards of 2: the release's first shard and a shorter second one."""
    from scod_bench.generation.generate import GenerateRequest, generate_split
    from scod_bench.generation.splits import load_spec

    out = tmp_path_factory.mktemp("prefix") / "test-id"
    generate_split(GenerateRequest(load_spec("test-id"), "custom", 3, out, shard_size=2), progress=False)
    return out


def test_a_smaller_generated_size_is_checked_against_the_first_rows_of_a_pinned_size(release, prefix_split):
    r = cli("verify", str(prefix_split), "--release", str(release))
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("matches v1 release: the first 3 tuples of v1 mini test-id, every row identical "
                               "(1 of 2 shard(s) byte-identical, 1 cut unlike the release's shards)")


def test_a_changed_label_in_a_prefix_split_is_not_the_release(release, prefix_split, tmp_path):
    copy = tmp_path / "prefix"
    shutil.copytree(prefix_split, copy)

    _rewrite(copy / SHARD, 0, "mask1", _flip_corner)
    report = verify_split(copy, release)
    assert report.exit_code == 1 and report.rows_differing("labels") == ["v1/test-id/000002"]
    assert report.lines()[0] == "NOT the v1 release: the first 3 tuples of v1 mini test-id holds other tuples or labels"


def test_a_generated_size_larger_than_every_pin_is_one_clear_error(release, copy):
    m = json.loads((copy / "manifest.json").read_text())
    m["files"][1]["num_rows"] = 3
    (copy / "manifest.json").write_text(json.dumps(dict(m, size_name="custom", size=5)))
    r = cli("verify", str(copy), "--release", str(release))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].endswith("pins no test-id split of 5 or more tuples (pinned: mini (4))")


def test_the_shipped_release_pins_every_mini_split():
    rel = load_release("v1")
    minis = sorted(s for s, sizes in rel["splits"].items() if "mini" in sizes)
    assert minis == ["test-gen", "test-gen-fov", "test-gen-object", "test-gen-scene", "test-id", "train", "train-dr",
                     "train-dr-blocked", "train-dr-drift", "train-dr-nudge", "train-dr-nudge-small", "train-mix",
                     "val"]
    for sizes in rel["splits"].values():
        for entry in sizes.values():
            assert sum(f["num_rows"] for f in entry["files"]) == entry["size"] == sum(entry["outcome_counts"].values())
            assert all(len(f["rows"]) == f["num_rows"] for f in entry["files"])


def test_the_shipped_release_pins_the_full_official_training_split_and_val():
    from scod_bench.generation.splits import load_spec

    rel = load_release("v1")
    assert "train-mix" in rel["official_train"]
    for split in ("train-mix", "val"):
        entry = rel["splits"][split]["full"]
        assert entry["size"] == load_spec(split).sizes["full"]
        assert entry["revision"] == rel["splits"][split]["mini"]["revision"] == 2


def test_every_full_pin_begins_with_the_rows_of_its_mini_pin():
    """Tuple i does not depend on the size: a mini split is the first rows of the full one."""
    rel = load_release("v1")
    both = {s: d for s, d in rel["splits"].items() if {"mini", "full"} <= set(d)}
    assert {"train-mix", "val", "test-id", "test-gen"} <= set(both)
    for split, sizes in both.items():
        full, mini = ([r for f in sizes[z]["files"] for r in f["rows"]] for z in ("full", "mini"))
        assert full[:len(mini)] == mini, split
        assert sizes["full"]["generator_version"] == sizes["mini"]["generator_version"], split


def test_download_source_generate_makes_the_mini_test_id_of_the_release_here(tmp_path):
    """On every CI machine: the mini test-id generated here is the pinned release, row for row (byte for byte
    on a CPU of the release's model; elsewhere the shard records another machine as its provenance)."""
    out = tmp_path / "test-id"
    r = cli("download", "--split", "test-id", "--size", "mini", "--source", "generate", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"matches v1 release: v1 mini test-id, (1 shard\(s\) byte-identical|every row identical)",
                     r.stdout), r.stdout
    preds = tmp_path / "naive.jsonl"
    ckpt = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints" / "naive.pt"
    assert cli("predict", "--checkpoint", str(ckpt), "--data", str(out), "--out", str(preds), "--quiet").returncode == 0
    ev = cli("evaluate", str(preds), "--data", str(out), "--json", str(tmp_path / "report.json"))
    assert ev.returncode == 0, ev.stderr
    assert json.loads((tmp_path / "report.json").read_text())["dataset"]["size"] == 60
    from scod_bench.evaluation.leaderboard import release_of

    assert release_of(out, "v1") == "v1 r2"  # its entries pair with the release's on any CPU (bytes or rows)


def test_an_unlisted_extra_shard_is_not_the_release_as_its_readers_read_it(release, copy):
    shutil.copy(copy / SHARD, copy / "data" / "test-id-00002-of-00002.parquet")  # load_dataset would read 6 rows
    r = cli("verify", str(copy), "--release", str(release))
    assert r.returncode == 1, r.stdout
    assert r.stdout.startswith("NOT a copy of the v1 release as its readers read it")
    assert "1 shard(s) in data/ that manifest.json does not list (data/test-id-00002-of-00002.parquet)" in r.stdout


def test_a_manifest_whose_sha256_disagrees_with_its_shard_is_not_the_release(release, copy):
    m = json.loads((copy / "manifest.json").read_text())
    m["files"][0]["sha256"] = "0" * 64
    (copy / "manifest.json").write_text(json.dumps(m))
    r = cli("verify", str(copy), "--release", str(release))
    assert r.returncode == 1 and "manifest.json records" in r.stdout and "the evaluator refuses it" in r.stdout
