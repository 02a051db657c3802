"""Download from a real HTTP server on 127.0.0.1 and from a directory, with verification."""

import functools
import http.server
import json
import shutil
import subprocess
import sys
import threading

import datasets
import pytest
from corrupting import flip_middle_byte

from scod_bench.data.download import DownloadError, DownloadRequest, download_split


@pytest.fixture(scope="module")
def root(generated_root):
    return generated_root


@pytest.fixture()
def server(root):
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    handler.log_message = lambda *a, **k: None
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def make_req(generated_split, tmp_path_factory):
    """DownloadRequest(out, source) checked against a release file that pins the split served here."""
    release = tmp_path_factory.mktemp("release") / "release.json"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "pin", str(generated_split), "--release", str(release)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return lambda out, source, **kw: DownloadRequest("test-id", "v1", "mini", out, source, release_file=release, **kw)


def test_http_mirror_download_verifies_and_loads(make_req, server, tmp_path):
    out = tmp_path / "dl"
    res = download_split(make_req(out, server), progress=False)
    assert res["files"] == 2 and res["reused"] == 0
    m = json.loads((out / "manifest.json").read_text())
    assert m["source"] == "downloaded" and m["downloaded_from"] == server
    assert len(datasets.load_dataset(str(out), split="test_id")) == 4


def test_second_download_reuses_verified_files(make_req, server, tmp_path):
    out = tmp_path / "dl"
    download_split(make_req(out, server), progress=False)
    assert download_split(make_req(out, server), progress=False)["reused"] == 2


def test_partial_file_is_completed(make_req, server, root, tmp_path):
    out = tmp_path / "dl"
    src = sorted((root / "v1" / "mini" / "test-id" / "data").glob("*.parquet"))[0]
    from scod_bench.data.download import staging_dir

    (staging_dir(out) / "data").mkdir(parents=True)
    (staging_dir(out) / "data" / (src.name + ".part")).write_bytes(src.read_bytes()[: len(src.read_bytes()) // 2])
    download_split(make_req(out, server), progress=False)
    assert (out / "data" / src.name).read_bytes() == src.read_bytes()
    assert not list((out / "data").glob("*.part")) and not staging_dir(out).exists()


def test_flipped_byte_fails_naming_the_file_and_leaves_no_bad_file(make_req, root, tmp_path):
    bad_root = tmp_path / "bad"
    shutil.copytree(root, bad_root)
    victim = sorted((bad_root / "v1" / "mini" / "test-id" / "data").glob("*.parquet"))[1]
    flip_middle_byte(victim)
    out = tmp_path / "dl"
    with pytest.raises(DownloadError, match=victim.name + ".*sha256"):
        download_split(make_req(out, str(bad_root)), progress=False)
    assert not (out / "data" / victim.name).exists() and not (out / "manifest.json").exists()


def test_manifest_path_escaping_the_directory_is_refused(make_req, root, tmp_path):
    evil = tmp_path / "evil"
    shutil.copytree(root, evil)
    mpath = evil / "v1" / "mini" / "test-id" / "manifest.json"
    m = json.loads(mpath.read_text())
    m["files"][0]["path"] = "../../outside.parquet"
    mpath.write_text(json.dumps(m))
    with pytest.raises(DownloadError, match="escapes"):
        download_split(make_req(tmp_path / "dl", str(evil)), progress=False)
    assert not (tmp_path / "outside.parquet").exists()


def test_local_directory_source_works(make_req, root, tmp_path):
    out = tmp_path / "dl"
    assert download_split(make_req(out, str(root)), progress=False)["files"] == 2
    assert (out / "README.md").exists()


def test_offline_hub_source_suggests_generate(tmp_path):
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "download", "--split", "test-id", "--out",
                        str(tmp_path / "x"), "--quiet"], capture_output=True, text=True, timeout=300,
                       env={**__import__("os").environ, "HF_HUB_OFFLINE": "1"})
    assert r.returncode == 2
    assert "--source generate" in r.stderr


def test_published_directory_is_a_download_mirror(make_req, generated_split, tmp_path):
    """publish copies a split to <root>/<version>/<size>/<split>; download from it verifies."""
    from scod_bench.data.publish import PublishRequest, publish_split

    mirror = tmp_path / "mirror"
    where = publish_split(PublishRequest(generated_split, str(mirror)))
    assert where.endswith("v1/mini/test-id")
    assert publish_split(PublishRequest(generated_split, str(mirror))) == where  # idempotent
    res = download_split(make_req(tmp_path / "dl", str(mirror)), progress=False)
    assert res["files"] == 2


def test_publish_refuses_a_corrupt_split_and_writes_nothing(generated_split, tmp_path):
    from scod_bench.data.publish import PublishError, PublishRequest, publish_split

    copy = tmp_path / "split"
    shutil.copytree(generated_split, copy)
    shard = sorted((copy / "data").glob("*.parquet"))[0]
    shard.write_bytes(shard.read_bytes()[:-10])
    with pytest.raises(PublishError, match="truncated or corrupt"):
        publish_split(PublishRequest(copy, str(tmp_path / "mirror")))
    assert not (tmp_path / "mirror").exists()
