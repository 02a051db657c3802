"""``scod-bench download`` from a hostile mirror on 127.0.0.1: bounded bodies, stalls, forged splits, bad
manifests, untrustworthy ``.part`` files and planted symbolic links; one line, exit 2, nothing left."""

import hashlib
import http.server
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_errors import one_line
from corrupting import flip_middle_byte

from scod_bench.data.download import staging_dir

REL = "v1/mini/test-id"


@pytest.fixture(scope="module")
def release(generated_split, tmp_path_factory):
    path = tmp_path_factory.mktemp("release") / "release.json"
    r = cli("pin", generated_split, "--release", path)
    assert r.returncode == 0, r.stderr
    return path


@pytest.fixture(scope="module")
def files(generated_split):
    """The served files: {relative path under REL: bytes}."""
    return {p.relative_to(generated_split).as_posix(): p.read_bytes()
            for p in sorted(generated_split.rglob("*")) if p.is_file()}


class Mirror:
    """A mirror on 127.0.0.1: serves ``files``; ``behave[path]`` overrides one path's answer with a callable
    ``(handler) -> None`` that writes the response itself."""

    def __init__(self, files):
        self.files, self.behave, self.ranges = dict(files), {}, []
        mirror = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def do_GET(self):
                rel = self.path.lstrip("/")
                mirror.ranges.append((rel, self.headers.get("Range")))
                if not rel.startswith(REL + "/"):
                    return self.send_error(404)
                rel = rel[len(REL) + 1:]
                if rel in mirror.behave:
                    return mirror.behave[rel](self)
                if rel not in mirror.files:
                    return self.send_error(404)
                body = mirror.files[rel]
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"

    def manifest(self) -> dict:
        return json.loads(self.files["manifest.json"])

    def set_manifest(self, doc) -> None:
        self.files["manifest.json"] = json.dumps(doc).encode()

    def shard(self) -> str:
        return self.manifest()["files"][0]["path"]

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def mirror(files):
    m = Mirror(files)
    yield m
    m.close()


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def download(mirror, out, release, *extra, timeout=300):
    return cli("download", "--split", "test-id", "--size", "mini", "--out", out, "--source", mirror.url,
               "--release", release, "--quiet", *extra, timeout=timeout)


def shards(out: Path) -> list[str]:
    return sorted(p.name for p in (out / "data").glob("*")) if (out / "data").is_dir() else []


def endless(handler):
    handler.send_response(200)
    handler.end_headers()
    try:
        while True:
            handler.wfile.write(b"\0" * 65536)
    except OSError:
        pass


def test_a_good_mirror_downloads_and_says_it_matches_the_release(mirror, release, tmp_path):
    r = download(mirror, tmp_path / "dl", release)
    assert r.returncode == 0, r.stderr
    assert "matches v1 release: v1 mini test-id" in r.stdout


def test_a_forged_but_self_consistent_split_is_refused_naming_the_release_and_removed(mirror, release, tmp_path):
    shard = mirror.shard()
    forged = tmp_path / "forged.parquet"
    forged.write_bytes(mirror.files[shard])
    flip_middle_byte(forged)
    mirror.files[shard] = forged.read_bytes()
    doc = mirror.manifest()
    doc["files"][0]["sha256"] = hashlib.sha256(mirror.files[shard]).hexdigest()
    mirror.set_manifest(doc)
    out = tmp_path / "dl"
    one_line(download(mirror, out, release), "are not the v1 mini test-id release", "removed them",
             decoder_noise=True)
    assert not (out / "manifest.json").exists() and not any(n.endswith(".parquet") for n in shards(out))


def test_a_split_the_release_does_not_pin_needs_no_release_check(mirror, tmp_path):
    empty = tmp_path / "release.json"
    empty.write_text(json.dumps({"version": "v1", "official_train": ["train"], "splits": {}}))
    one_line(download(mirror, tmp_path / "dl", empty), "pins no mini test-id split", "--no-release-check")
    assert not (tmp_path / "dl").exists()
    r = download(mirror, tmp_path / "dl", empty, "--no-release-check")
    assert r.returncode == 0 and "not checked against the release" in r.stdout, r.stderr


def test_an_endless_shard_body_stops_just_past_the_manifest_size(mirror, release, tmp_path):
    shard = mirror.shard()
    size = mirror.manifest()["files"][0]["bytes"]
    mirror.behave[shard] = endless
    out = tmp_path / "dl"
    t = time.monotonic()
    one_line(download(mirror, out, release, timeout=120), f"more than the {size:,} bytes expected")
    assert time.monotonic() - t < 60
    assert not (out / "manifest.json").exists() and not any(n.endswith(".parquet") for n in shards(out))


def test_an_endless_manifest_stops_at_the_cap(mirror, release, tmp_path):
    mirror.behave["manifest.json"] = endless
    one_line(download(mirror, tmp_path / "dl", release, timeout=120), "manifest.json", "bytes expected")
    assert not (tmp_path / "dl").exists() and not staging_dir(tmp_path / "dl").exists()


def test_a_stalled_body_ends_within_the_stall_timeout_and_keeps_its_part(mirror, release, tmp_path):
    shard = mirror.shard()
    body = mirror.files[shard]

    def drip(handler):
        handler.send_response(200)
        handler.send_header("Content-Length", str(len(body)))
        handler.end_headers()
        try:
            handler.wfile.write(body[:1000])
            handler.wfile.flush()
            for b in body[1000:]:
                handler.wfile.write(bytes([b]))
                handler.wfile.flush()
                time.sleep(0.1)
        except OSError:
            pass

    mirror.behave[shard] = drip
    out = tmp_path / "dl"
    t = time.monotonic()
    one_line(download(mirror, out, release, "--stall-timeout", "2", timeout=120), "stalled", "run the command again")
    assert time.monotonic() - t < 30
    part = staging_dir(out) / (shard + ".part")  # kept beside --out, which is not made yet
    assert part.exists() and 1000 <= part.stat().st_size < len(body) and not out.exists()
    del mirror.behave[shard]
    r = download(mirror, out, release)  # the next run finishes it
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("doc, needle", [
    ("[" * 200_000 + "]" * 200_000, "not valid JSON"),
    ([{"files": []}], "lists no files"),
    ({"files": [{"path": "data/x.parquet", "sha256": "0" * 64}]}, "files[0] is not an object"),
    ({"files": [{"path": "data/x.parquet", "bytes": "1279427", "sha256": "0" * 64}]}, "files[0] is not an object"),
    ({"files": ["data/x.parquet"]}, "files[0] is not an object"),
    ({"files": [{"path": 7, "bytes": 1, "sha256": "0" * 64}]}, "files[0] is not an object"),
    ({"files": [{"path": "data/", "bytes": 1, "sha256": "0" * 64}]}, "not a data/<name>.parquet shard"),
    ({"files": [{"path": "data/x", "bytes": 1, "sha256": "0" * 64},
                {"path": "data/x/y.parquet", "bytes": 1, "sha256": "0" * 64}]}, "not a data/<name>.parquet shard"),
], ids=["nested", "list", "no-bytes", "string-bytes", "string-entry", "int-path", "data-dir", "file-then-dir"])
def test_a_malformed_manifest_is_one_line_and_writes_nothing(mirror, release, tmp_path, doc, needle):
    good = mirror.manifest()
    if isinstance(doc, dict):
        doc = dict(good, **doc)
    mirror.files["manifest.json"] = (doc if isinstance(doc, str) else json.dumps(doc)).encode()
    out = tmp_path / "dl"
    one_line(download(mirror, out, release), needle)
    assert not list(out.rglob("*"))


def test_a_part_longer_than_the_file_is_fetched_again(mirror, release, tmp_path):
    shard = mirror.shard()
    out = tmp_path / "dl"
    (staging_dir(out) / "data").mkdir(parents=True)
    (staging_dir(out) / (shard + ".part")).write_bytes(b"\0" * (len(mirror.files[shard]) + 10))
    r = download(mirror, out, release)
    assert r.returncode == 0, r.stderr
    assert (out / shard).read_bytes() == mirror.files[shard]


def test_a_dropped_connection_keeps_the_part_and_the_next_run_resumes_with_a_range(mirror, release, tmp_path):
    shard = mirror.shard()
    body = mirror.files[shard]

    def half(handler):
        handler.send_response(200)
        handler.send_header("Content-Length", str(len(body)))
        handler.end_headers()
        handler.wfile.write(body[:len(body) // 2])
        handler.wfile.flush()
        handler.close_connection = True

    def ranged(handler):
        start = int(handler.headers["Range"].split("=")[1].rstrip("-"))
        handler.send_response(206)
        handler.send_header("Content-Range", f"bytes {start}-{len(body) - 1}/{len(body)}")
        handler.send_header("Content-Length", str(len(body) - start))
        handler.end_headers()
        handler.wfile.write(body[start:])

    mirror.behave[shard] = half
    out = tmp_path / "dl"
    one_line(download(mirror, out, release), "run the command again to resume")
    part = staging_dir(out) / (shard + ".part")
    assert part.stat().st_size == len(body) // 2
    mirror.behave[shard] = ranged
    r = download(mirror, out, release)
    assert r.returncode == 0, r.stderr
    assert (REL + "/" + shard, f"bytes={len(body) // 2}-") in mirror.ranges
    assert (out / shard).read_bytes() == body


def test_a_symlink_planted_at_a_part_file_is_refused_and_its_target_untouched(mirror, release, tmp_path):
    shard = mirror.shard()
    out = tmp_path / "dl"
    (staging_dir(out) / "data").mkdir(parents=True)
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    (staging_dir(out) / (shard + ".part")).symlink_to(target)
    one_line(download(mirror, out, release), "is a symbolic link")
    assert target.read_text() == "keep me"


def test_a_symlinked_data_folder_is_refused(mirror, release, tmp_path):
    out = tmp_path / "dl"
    staging_dir(out).mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (staging_dir(out) / "data").symlink_to(elsewhere)
    one_line(download(mirror, out, release), "is a symbolic link")
    assert not list(elsewhere.iterdir())


def test_a_symlinked_or_foreign_out_is_refused_and_left_alone(mirror, release, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "link").symlink_to(elsewhere)
    one_line(download(mirror, tmp_path / "link", release), "is a symbolic link")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "keep.txt").write_text("mine")
    one_line(download(mirror, tmp_path / "notes", release), "not a split directory")
    (tmp_path / "file").write_text("mine")
    one_line(download(mirror, tmp_path / "file", release), "is a file, not a split directory")
    assert not list(elsewhere.iterdir()) and (tmp_path / "notes" / "keep.txt").read_text() == "mine"
    assert (tmp_path / "file").read_text() == "mine"


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def verified_copy(mirror, release, tmp_path):
    out = tmp_path / "copy"
    r = download(mirror, out, release)
    assert r.returncode == 0, r.stderr
    return out, _tree(out)


def test_a_failed_download_leaves_a_verified_copy_byte_for_byte(verified_copy, release, tmp_path):
    out, before = verified_copy
    (tmp_path / "empty").mkdir()
    one_line(cli("download", "--split", "test-id", "--size", "mini", "--out", out, "--source", tmp_path / "empty",
                 "--release", release, "--quiet"), "missing from the source")
    assert _tree(out) == before and not staging_dir(out).exists()


def test_a_refused_forgery_leaves_a_verified_copy_and_none_of_the_mirror_files(verified_copy, mirror, release,
                                                                              tmp_path):
    out, before = verified_copy
    shard = mirror.shard()
    forged = tmp_path / "forged.parquet"
    forged.write_bytes(mirror.files[shard])
    flip_middle_byte(forged)
    mirror.files[shard] = forged.read_bytes()
    mirror.files["README.md"] = b"<script>hostile readme</script>"
    doc = mirror.manifest()
    doc["files"][0]["sha256"] = hashlib.sha256(mirror.files[shard]).hexdigest()
    mirror.set_manifest(doc)
    one_line(download(mirror, out, release), "are not the v1 mini test-id release", "--out is unchanged",
             decoder_noise=True)
    assert _tree(out) == before and not staging_dir(out).exists()


def test_a_good_download_replaces_an_older_copy_reusing_its_verified_shards(verified_copy, mirror, release):
    out, before = verified_copy
    (out / "README.md").write_text("edited")
    r = download(mirror, out, release)
    assert r.returncode == 0, r.stderr
    assert "(2 already present)" in r.stdout and _tree(out) == before


def _local_source(generated_split, root: Path, size: str, edit=lambda m: m) -> Path:
    import shutil

    where = root / "v1" / size / "test-id"
    shutil.copytree(generated_split, where)
    (where / "manifest.json").write_text(json.dumps(edit(json.loads((where / "manifest.json").read_text()))))
    return root


@pytest.fixture
def release_with_full(release, tmp_path):
    """The test release, also pinning a 'full' test-id (the same rows as its mini one)."""
    doc = json.loads(release.read_text())
    doc["splits"]["test-id"]["full"] = dict(doc["splits"]["test-id"]["mini"])
    path = tmp_path / "release-full.json"
    path.write_text(json.dumps(doc))
    return path


def test_the_mini_split_served_at_the_full_path_is_not_the_full_split(generated_split, release_with_full, tmp_path):
    src = _local_source(generated_split, tmp_path / "src", "full")
    r = cli("download", "--split", "test-id", "--size", "full", "--out", tmp_path / "dl", "--source", src,
            "--release", release_with_full, "--quiet")
    one_line(r, "manifest size_name is 'mini', expected 'full'")
    assert not (tmp_path / "dl").exists()


def test_a_prefix_of_the_release_is_not_the_split_asked_for(generated_split, release, tmp_path):
    def cut(m):
        return dict(m, files=m["files"][:1], size=2, size_name="custom")

    src = _local_source(generated_split, tmp_path / "src", "mini", cut)
    r = cli("download", "--split", "test-id", "--size", "mini", "--out", tmp_path / "dl", "--source", src,
            "--release", release, "--quiet")
    one_line(r, "manifest size_name is 'custom', expected 'mini'")


def test_a_variant_version_is_checked_against_its_own_release_not_its_base(generated_split, release, tmp_path):
    src = tmp_path / "src"
    _local_source(generated_split, src, "mini", lambda m: dict(m, version="v1+res256"))
    (src / "v1+res256").mkdir()
    (src / "v1" / "mini").rename(src / "v1+res256" / "mini")
    r = cli("download", "--split", "test-id", "--size", "mini", "--version", "v1+res256", "--out", tmp_path / "dl",
            "--source", src, "--release", release, "--quiet")
    one_line(r, "not 'v1+res256'", "--no-release-check")
    assert not (tmp_path / "dl").exists()
