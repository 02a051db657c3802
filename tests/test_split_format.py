"""The on-disk format of a split directory has one home (scod_bench/data/split_format.py): its names and shard
reading, used by every module that reads a split."""

import re
from pathlib import Path

import pytest

from scod_bench.data.manifest import read_manifest, split_files
from scod_bench.data.split_format import MANIFEST, ShardError, read_shard, shard_name, shard_rows

REPO = Path(__file__).resolve().parents[1]
OWN = {"data/split_format.py", "evaluation/tuple_scores.py"}  # the format's home; the per-tuple scores file


def test_a_generated_split_is_laid_out_as_the_format_says(generated_split):
    files = split_files(generated_split, read_manifest(generated_split))
    assert (generated_split / MANIFEST).is_file()
    assert [f.name for f in files] == [shard_name("test-id", j, 2) for j in range(2)]
    assert sum(shard_rows(f) for f in files) == 4
    assert read_shard(files[0], ["id"]).column("id").to_pylist() == ["v1/test-id/000000", "v1/test-id/000001"]


def test_a_damaged_shard_is_one_line_naming_the_file_and_the_fix(tmp_path, generated_split):
    bad = tmp_path / "cut.parquet"
    bad.write_bytes(split_files(generated_split, read_manifest(generated_split))[0].read_bytes()[:5000])
    for read in (lambda: read_shard(bad, ["id"]), lambda: shard_rows(bad)):
        with pytest.raises(ShardError) as err:
            read()
        assert len(str(err.value).splitlines()) == 1
        assert str(bad) in str(err.value) and "download or generate the split again" in str(err.value)


def test_no_module_but_the_format_reads_a_shard_or_spells_the_manifest_name_itself():
    offenders = []
    for path in (REPO / "scod_bench").rglob("*.py"):
        rel = path.relative_to(REPO / "scod_bench").as_posix()
        if rel in OWN:
            continue
        code = path.read_text()
        if re.search(r"pq\.read_table|ParquetFile\(|[\"']manifest\.json[\"']", code):
            offenders.append(rel)
    assert offenders == []
