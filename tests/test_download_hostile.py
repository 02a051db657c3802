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
from corrupting import flip_middle_byte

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


def one_line(r, *needles, decoder_noise=False):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    if decoder_noise:  # libpng reports a damaged image on stderr itself while verify decodes the forged rows
        lines = [x for x in lines if not x.startswith("libpng error")]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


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
    one_line(download(mirror, out, release), "are not the v1 release", "removed them", decoder_noise=True)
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
    assert not list((tmp_path / "dl").iterdir())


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
    part = out / (shard + ".part")
    assert part.exists() and 1000 <= part.stat().st_size < len(body)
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
    (out / "data").mkdir(parents=True)
    (out / (shard + ".part")).write_bytes(b"\0" * (len(mirror.files[shard]) + 10))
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
    part = out / (shard + ".part")
    assert part.stat().st_size == len(body) // 2
    mirror.behave[shard] = ranged
    r = download(mirror, out, release)
    assert r.returncode == 0, r.stderr
    assert (REL + "/" + shard, f"bytes={len(body) // 2}-") in mirror.ranges
    assert (out / shard).read_bytes() == body


def test_a_symlink_planted_at_a_part_file_is_refused_and_its_target_untouched(mirror, release, tmp_path):
    shard = mirror.shard()
    out = tmp_path / "dl"
    (out / "data").mkdir(parents=True)
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    (out / (shard + ".part")).symlink_to(target)
    one_line(download(mirror, out, release), "is a symbolic link")
    assert target.read_text() == "keep me"


def test_a_symlinked_data_folder_is_refused(mirror, release, tmp_path):
    out = tmp_path / "dl"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "data").symlink_to(elsewhere)
    one_line(download(mirror, out, release), "is a symbolic link")
    assert not list(elsewhere.iterdir())
