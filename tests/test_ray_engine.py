"""``generate --engine ray`` on a real two-node Ray cluster on this machine (127.0.0.1): the same bytes
as the local engine, a killed worker retried, a killed driver resumed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

from killing import kill_when_exists  # noqa: E402

SHARDS = ["test-id-00000-of-00002.parquet", "test-id-00001-of-00002.parquet"]


@pytest.fixture(scope="module")
def cluster():
    """A head node and a second node, one CPU each: tuples run on both."""
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    yield c
    c.shutdown()


def _generate(out: Path, address: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "scod_bench.cli", "generate", "--split", "test-id", "--size", "4", "--shard-size",
            "2", "--out", str(out), "--engine", "ray", "--address", address, "--quiet", *extra]


def _same_shards(a: Path, b: Path) -> None:
    for name in SHARDS:
        assert (a / "data" / name).read_bytes() == (b / "data" / name).read_bytes(), name


def _manifest_core(d: Path) -> dict:
    m = json.loads((d / "manifest.json").read_text())
    return {k: v for k, v in m.items() if k not in ("created", "engine", "size_name")}


def _ray_pids() -> list[int]:
    """Worker processes running a tuple task (Ray titles them after the task's name)."""
    out = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True).stdout
    return [int(line.split(None, 1)[0]) for line in out.splitlines() if "ray::scod_bench_tuple" in line]


def test_two_node_cluster_writes_the_local_engines_bytes(cluster, generated_split, tmp_path):
    out = tmp_path / "ray"
    r = subprocess.run(_generate(out, cluster.address), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    _same_shards(out, generated_split)
    assert _manifest_core(out) == _manifest_core(generated_split)
    assert json.loads((out / "manifest.json").read_text())["engine"]["name"] == "ray"


def test_a_worker_killed_mid_tuple_is_retried_and_the_bytes_stay_the_same(cluster, generated_split, tmp_path):
    out = tmp_path / "ray"
    proc = subprocess.Popen(_generate(out, cluster.address), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    killed, deadline = None, time.time() + 300
    while killed is None and proc.poll() is None and time.time() < deadline:
        pids = _ray_pids()
        if pids:
            time.sleep(1.0)  # let it get into the simulator
            try:
                os.kill(pids[0], signal.SIGKILL)
                killed = pids[0]
            except ProcessLookupError:
                pass
        time.sleep(0.05)
    _, err = proc.communicate(timeout=600)
    assert killed is not None, "no tuple task was seen running"
    assert proc.returncode == 0, err[-2000:]
    _same_shards(out, generated_split)


def test_a_killed_driver_resumes_from_its_finished_shard(cluster, generated_split, tmp_path):
    out = tmp_path / "ray"
    kill_when_exists(_generate(out, cluster.address), out / "data" / SHARDS[0])
    assert (out / "data" / SHARDS[0]).exists() and not (out / "manifest.json").exists()
    r = subprocess.run(_generate(out, cluster.address), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    _same_shards(out, generated_split)


def test_an_unreachable_cluster_is_one_clear_error(tmp_path):
    r = subprocess.run(_generate(tmp_path / "x", "127.0.0.1:9"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert "cannot join the Ray cluster at 127.0.0.1:9" in r.stderr
    assert not (tmp_path / "x" / "data").exists()
