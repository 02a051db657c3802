"""Split generation: real SAPIEN tuples into real Parquet through `datasets`."""

import json
import shutil
from pathlib import Path

import datasets
import pyarrow.parquet as pq
import pytest
from corrupting import flip_middle_byte

from scod_bench.core.errors import ScodError
from scod_bench.data.manifest import sha256_of
from scod_bench.generation.generate import GenerateRequest, generate_split
from scod_bench.generation.splits import load_spec, target_outcome

N, SHARD = 4, 2


def _req(out, **kw):
    return GenerateRequest(load_spec("test-id"), "mini", N, out, shard_size=SHARD, **kw)


@pytest.fixture(scope="module")
def reference(generated_split):
    return generated_split


def _shard_bytes(out):
    return {p.name: p.read_bytes() for p in sorted((out / "data").glob("*.parquet"))}


def test_split_loads_with_datasets_from_the_directory_and_as_parquet(reference):
    ds = datasets.load_dataset(str(reference), split="test_id")
    assert len(ds) == N and ds.features["outcome"].names == ["identical", "different", "moved"]
    row = ds[0]
    assert row["id"] == "v1/test-id/000000" and row["obs1"].size == (128, 128) and row["mask1"].mode == "1"
    pq = datasets.load_dataset("parquet", data_files=str(reference / "data" / "*.parquet"), split="train")
    assert len(pq) == N


def test_v1_tuples_are_those_v1_was_published_with(reference):
    """Sampling and labels of v1 are frozen: rows 0-3 equal the recorded rows of the full split."""
    recorded = json.loads((Path(__file__).parent / "data" / "v1_test-id_rows_0-3.json").read_text())["rows"]
    keys = list(recorded[0])
    rows = [r for p in sorted((reference / "data").glob("*.parquet")) for r in pq.read_table(p, columns=keys).to_pylist()]
    assert rows == recorded


def test_v1_pixels_and_masks_are_those_v1_was_published_with(reference):
    """Pixels are pinned too: the digests of rows 0-3's decoded images and masks equal the recorded ones."""
    from scod_bench.data.release import shard_digests

    recorded = json.loads((Path(__file__).parent / "data" / "v1_test-id_rows_0-3.json").read_text())["digests"]
    got = {}
    for p in sorted((reference / "data").glob("*.parquet")):
        d = shard_digests(p)
        got.update({i: {"labels": lab, "pixels": pix} for i, lab, pix in zip(d["id"], d["labels"], d["pixels"])})
    assert got == recorded


def test_the_256_variant_renders_the_same_experiment_and_the_process_switches_sessions_cleanly(reference, tmp_path):
    from scod_bench.data.torch_dataset import SCODDataset

    out = tmp_path / "res256"
    generate_split(GenerateRequest(load_spec("test-id", "v1+res256"), "custom", 1, out), progress=False)
    assert json.loads((out / "manifest.json").read_text())["version"] == "v1+res256"
    item = SCODDataset(out)[0]
    assert item["id"] == "v1+res256/test-id/000000" and tuple(item["obs1"].shape) == (3, 256, 256)
    recorded = json.loads((Path(__file__).parent / "data" / "v1_test-id_rows_0-3.json").read_text())["rows"][0]
    keys = ["outcome", "seed", "attempt", "actions", "permutation", "start_pose"]
    row = pq.read_table(next((out / "data").glob("*.parquet")), columns=keys).to_pylist()[0]
    assert row == {k: recorded[k] for k in keys}
    back = tmp_path / "back-to-128"  # the process's next 128x128 session writes the same bytes as the first
    generate_split(_req(back, shard=(0, 2)), progress=False)
    name = sorted((reference / "data").glob("*.parquet"))[0].name
    assert (back / "data" / name).read_bytes() == (reference / "data" / name).read_bytes()


def test_tuples_have_their_target_outcome_and_are_unambiguous(reference):
    ds = datasets.load_dataset(str(reference), split="test_id")
    spec = load_spec("test-id")
    names = ds.features["outcome"].names
    assert [names[o] for o in ds["outcome"]] == [target_outcome(spec, i) for i in range(N)]
    assert not any(ds["ambiguous"])


def test_manifest_lists_every_file_with_its_hash_rows_and_counts(reference):
    m = json.loads((reference / "manifest.json").read_text())
    assert m["split"] == "test-id" and m["version"] == "v1" and m["size"] == N
    for f in m["files"]:
        path = reference / f["path"]
        assert f["sha256"] == sha256_of(path) and f["bytes"] == path.stat().st_size and f["num_rows"] == SHARD
    assert sum(m["outcome_counts"].values()) == N
    assert "llvmpipe" in m["renderer"]["device"] and m["software"]["sapien"]


def test_sharded_runs_give_the_same_files_as_one_run(reference, tmp_path):
    out = tmp_path / "sharded"
    first = generate_split(_req(out, shard=(1, 2)), progress=False)
    assert not first["complete"] and not (out / "manifest.json").exists()
    assert generate_split(_req(out, shard=(0, 2)), progress=False)["complete"]
    assert _shard_bytes(out) == _shard_bytes(reference)


def test_rerun_after_a_kill_regenerates_only_missing_shards_byte_identically(reference, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(reference, out)
    victim = sorted((out / "data").glob("*.parquet"))[1]
    victim.unlink()
    (out / "data" / f".{victim.name}.999.tmp").write_bytes(b"partial")  # a killed writer's leftover
    keep = sorted((out / "data").glob("*.parquet"))[0].stat().st_mtime_ns
    generate_split(_req(out), progress=False)
    assert _shard_bytes(out) == _shard_bytes(reference)
    assert sorted((out / "data").glob("*.parquet"))[0].stat().st_mtime_ns == keep


def test_rerun_on_a_finished_split_generates_nothing_and_keeps_its_manifest(reference, tmp_path):
    out = tmp_path / "done"
    shutil.copytree(reference, out)
    result = generate_split(_req(out), progress=False)
    assert result["generated"] == 0 and result["repaired"] == [] and result["manifest_kept"]
    assert (out / "manifest.json").read_bytes() == (reference / "manifest.json").read_bytes()


def test_rerun_on_a_finished_split_regenerates_a_corrupted_shard_and_keeps_its_manifest(reference, tmp_path):
    out = tmp_path / "corrupted"
    shutil.copytree(reference, out)
    victim = sorted((out / "data").glob("*.parquet"))[1]
    flip_middle_byte(victim)
    result = generate_split(_req(out), progress=False)
    assert result["repaired"] == [str(victim)] and result["generated"] == SHARD
    assert _shard_bytes(out) == _shard_bytes(reference)
    assert (out / "manifest.json").read_bytes() == (reference / "manifest.json").read_bytes()


def test_a_directory_with_another_shard_layout_is_refused(reference, tmp_path):
    out = tmp_path / "other"
    shutil.copytree(reference, out)
    with pytest.raises(ScodError, match="another size"):
        generate_split(GenerateRequest(load_spec("test-id"), "custom", 5, out, shard_size=SHARD), progress=False)


def test_cli_with_two_workers_writes_the_same_files(reference, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "cli"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "generate", "--split", "test-id", "--size", str(N),
                        "--shard-size", str(SHARD), "--workers", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "tuple" in r.stderr  # the progress bar
    assert _shard_bytes(out) == _shard_bytes(reference)


def test_recording_mcap_logs_leaves_the_data_unchanged(reference, tmp_path):
    out = tmp_path / "rec"
    generate_split(GenerateRequest(load_spec("test-id"), "mini", N, out, shard_size=SHARD, shard=(0, 2),
                                   record_mcap=True), progress=False)
    assert sorted(p.name for p in (out / "mcap").glob("*.mcap")) == ["000000.mcap", "000001.mcap"]
    name = sorted((reference / "data").glob("*.parquet"))[0].name
    assert (out / "data" / name).read_bytes() == (reference / "data" / name).read_bytes()


def test_a_kill_inside_a_shard_keeps_finished_tuples_and_resumes_byte_identically(reference, tmp_path):
    import sys

    from killing import kill_when_exists

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "scod_bench.cli", "generate", "--split", "test-id", "--size", str(N),
           "--shard-size", str(SHARD), "--out", str(out), "--quiet"]
    first_row = out / ".rows" / "000000.json"
    kill_when_exists(cmd, first_row)
    assert first_row.exists() and not list((out / "data").glob("*.parquet"))  # killed inside shard 0
    result = generate_split(_req(out), progress=False)
    assert result["reused_rows"] == 1 and result["generated"] == N - 1
    assert _shard_bytes(out) == _shard_bytes(reference)
    assert not (out / ".rows").exists()


def test_a_shard_cut_short_with_no_manifest_to_vouch_for_it_is_made_again(generated_root, tmp_path):
    out = tmp_path / "test-id"
    shutil.copytree(generated_root / "v1" / "mini" / "test-id", out)
    (out / "manifest.json").unlink()  # killed between the last shard and the manifest
    shard = sorted((out / "data").glob("*.parquet"))[1]
    good = shard.read_bytes()
    shard.write_bytes(good[: len(good) // 2])
    res = generate_split(GenerateRequest(load_spec("test-id"), "mini", 4, out, shard_size=2), progress=False)
    assert res["repaired"] == [str(shard)] and shard.read_bytes() == good and (out / "manifest.json").is_file()
