"""Download a split and verify every file against its manifest (no simulator import).

Sources (``--source``):

* ``hf://OWNER/NAME`` (default ``hf://scod-bench/scod-bench``): the Hugging Face Hub
  dataset repo, pinned to the dataset version as revision; ``HF_ENDPOINT`` or
  ``endpoint`` selects another Hub server;
* ``http://`` / ``https://`` base URL of a mirror;
* a local directory.

Every source has the layout ``<root>/<version>/<size>/<split>/`` holding
``manifest.json``, ``README.md`` and ``data/*.parquet``. Each file is downloaded
to ``<name>.part``, checked (bytes and sha256) and only then renamed; the
manifest is written last, so a directory with a ``manifest.json`` is complete and
verified. Files already present with the right hash are kept (resume).

What a mirror cannot do (each refused with one line, tested against servers on 127.0.0.1): send more
bytes than the manifest lists for a file (the transfer stops at size + 1 byte), a manifest over
``MANIFEST_CAP``, a body that stalls (fewer than ``STALL_BYTES`` in ``stall_s`` seconds; the ``.part``
is kept for the next run), a manifest path other than ``data/<name>.parquet``, a write through a
symbolic link inside ``--out``, and, unless ``release_check`` is off, a self-consistent split that is
not the pinned release (``verify``'s verdict; the files are removed).
"""

from __future__ import annotations

import http.client
import json
import os
import re
import shutil
import tempfile
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO, Any, Callable

from scod_bench.core.errors import ScodError

from .manifest import DownloadError, SplitError, check_manifest_doc, safe_member, verify_file
from .split_format import MANIFEST

DEFAULT_SOURCE = "hf://scod-bench/scod-bench"
MANIFEST_CAP = 16 << 20
"""The largest manifest.json accepted (the full train-mix's is about 200 KB)."""
README_CAP = 1 << 20
STALL_BYTES = 16 << 10
"""A transfer must receive at least this many bytes in every ``stall_s`` seconds."""
CHUNK = 64 << 10
_SHARD = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*\.parquet$")


@dataclass(frozen=True)
class DownloadRequest:
    split: str
    version: str
    size: str
    out: Path
    source: str = DEFAULT_SOURCE
    endpoint: str | None = None  # Hub endpoint override
    release_check: bool = True
    """Check the downloaded split against the pinned release (``verify``); off only for unpinned splits."""
    release_file: Path | None = None
    """The release file to check against (default: the package's ``splits/<version>/release.json``)."""
    stall_s: float = 60.0
    """Seconds in which a transfer must receive ``STALL_BYTES`` (and the longest wait for one read)."""


def _rel(req: DownloadRequest) -> str:
    return f"{req.version}/{req.size}/{req.split}"


def check_manifest(m: dict[str, Any], req: DownloadRequest, out: Path) -> list[tuple[Path, dict]]:
    """Validate a manifest for ``req``; returns (destination, entry) per data file."""
    for key, want in (("dataset", "scod-bench"), ("version", req.version), ("split", req.split)):
        if m.get(key) != want:
            raise DownloadError(f"manifest {key} is {m.get(key)!r}, expected {want!r}: wrong source or split")
    seen: set[str] = set()
    out_entries = []
    for f in m["files"]:
        dest = safe_member(out, f["path"])
        p = PurePosixPath(f["path"])
        if len(p.parts) != 2 or p.parts[0] != "data" or not _SHARD.match(p.parts[1]) or f["bytes"] < 0:
            raise DownloadError(f"manifest path {f['path'][:200]!r} is not a data/<name>.parquet shard (or its "
                                "bytes are negative); refusing this manifest")
        if p.as_posix() in seen:
            raise DownloadError(f"manifest lists {p.as_posix()!r} twice; refusing this manifest")
        seen.add(p.as_posix())
        out_entries.append((dest, f))
    return out_entries


def _no_link(path: Path) -> Path:
    """``path`` if it is not a symbolic link (a write would follow it out of ``--out``)."""
    if path.is_symlink():
        raise DownloadError(f"{path} is a symbolic link; refusing to write through it (remove it and run again)")
    return path


class _Fetcher:
    """Copies one relative path of the source to a local file, at most ``limit`` bytes."""

    def __init__(self, base: str, stall_s: float = 60.0):
        self.base, self.stall_s = base, stall_s

    def fetch(self, rel: str, dest: Path, limit: int, on_bytes: Callable[[int], None] = lambda n: None) -> None:
        raise NotImplementedError

    def _copy(self, src: IO[bytes], dest: Path, append: bool, have: int, limit: int, where: str,
              on_bytes: Callable[[int], None]) -> None:
        """Stream ``src`` into ``dest`` (appending at ``have`` bytes or from 0): stop past ``limit`` bytes
        (``dest`` removed) or when fewer than STALL_BYTES arrive in ``stall_s`` (``dest`` kept)."""
        flags = os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | (os.O_APPEND if append else os.O_TRUNC)
        try:
            fd = os.open(_no_link(dest), flags, 0o644)
        except OSError as exc:
            raise DownloadError(f"{dest}: cannot write ({exc.strerror})") from None
        window, got = time.monotonic(), 0
        with os.fdopen(fd, "wb") as f:
            while True:
                chunk = src.read1(CHUNK)  # what has arrived, so that a trickle is seen as one
                if not chunk:
                    return
                have += len(chunk)
                if have > limit:
                    f.close()
                    dest.unlink(missing_ok=True)
                    raise DownloadError(f"{where}: more than the {limit:,} bytes expected; the source is not "
                                        "serving this file (stopped and removed)")
                f.write(chunk)
                on_bytes(len(chunk))
                got += len(chunk)
                if time.monotonic() - window >= self.stall_s:
                    if got < STALL_BYTES:
                        raise DownloadError(f"{where}: stalled ({got} bytes in the last {self.stall_s:g} s); kept "
                                            f"{have:,} bytes in {dest.name}, run the command again to resume")
                    window, got = time.monotonic(), 0


class _LocalFetcher(_Fetcher):
    def fetch(self, rel: str, dest: Path, limit: int, on_bytes: Callable[[int], None] = lambda n: None) -> None:
        src = Path(self.base) / rel
        if not src.is_file():
            raise DownloadError(f"{src} is missing from the source")
        with open(src, "rb") as f:
            self._copy(f, dest, False, 0, limit, str(src), on_bytes)


class _HttpFetcher(_Fetcher):
    def fetch(self, rel: str, dest: Path, limit: int, on_bytes: Callable[[int], None] = lambda n: None) -> None:
        url = self.base.rstrip("/") + "/" + rel
        have = _no_link(dest).stat().st_size if dest.exists() else 0
        if have > limit:  # a .part longer than the file: not a prefix of it
            dest.unlink()
            have = 0
        headers = {"Range": f"bytes={have}-"} if have else {}
        try:
            with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=self.stall_s) as resp:
                resumed = bool(have) and resp.status == 206
                if resumed and not _range_starts_at(resp.headers.get("Content-Range"), have):
                    dest.unlink()  # a resume at another offset: start over without a range
                    return self.fetch(rel, dest, limit, on_bytes)
                if resumed:
                    on_bytes(have)
                self._copy(resp, dest, resumed, have if resumed else 0, limit, url, on_bytes)
        except urllib.error.HTTPError as exc:
            if exc.code == 416 and have:  # the server says the range is past the end: start over
                dest.unlink(missing_ok=True)
                return self.fetch(rel, dest, limit, on_bytes)
            raise DownloadError(f"{url}: HTTP {exc.code}") from None
        except (urllib.error.URLError, http.client.HTTPException, OSError) as exc:
            raise DownloadError(f"{url}: {exc}; what arrived is kept, run the command again to resume") from None


def _range_starts_at(content_range: str | None, start: int) -> bool:
    m = re.match(r"^bytes (\d+)-\d+/(\d+|\*)$", (content_range or "").strip())
    return m is not None and int(m.group(1)) == start


def _hub_snapshot(req: DownloadRequest, repo_id: str) -> Path:
    """Fetch the split's folder from the Hub into a temporary directory; returns its root."""
    try:
        from huggingface_hub import snapshot_download
    except ImportError as exc:
        raise DownloadError("huggingface_hub is not installed; `pip install huggingface_hub` "
                            "or use --source with a mirror URL or directory") from exc
    tmp = Path(tempfile.mkdtemp(prefix="scod-hub-"))
    try:
        snapshot_download(repo_id=repo_id, repo_type="dataset", revision=req.version, local_dir=str(tmp),
                          allow_patterns=[f"{_rel(req)}/*", f"{_rel(req)}/data/*"],
                          endpoint=req.endpoint or os.environ.get("HF_ENDPOINT"))
    except Exception as exc:  # noqa: BLE001 - the Hub client raises many types when offline
        shutil.rmtree(tmp, ignore_errors=True)
        raise DownloadError(
            f"cannot fetch {repo_id}@{req.version} from the Hugging Face Hub ({type(exc).__name__}); "
            f"offline? make it here and verify it against the release: scod-bench download --split {req.split} "
            f"--version {req.version} --size {req.size} --out {req.out} --source generate") from exc
    return tmp


def _fetcher_for(req: DownloadRequest) -> tuple[_Fetcher, Path | None]:
    src = req.source
    if src.startswith("hf://"):
        root = _hub_snapshot(req, src[len("hf://"):])
        return _LocalFetcher(str(root / _rel(req)), req.stall_s), root
    if src.startswith(("http://", "https://")):
        return _HttpFetcher(src.rstrip("/") + "/" + _rel(req), req.stall_s), None
    root = Path(src)
    if not root.is_dir():
        raise DownloadError(f"source '{src}' is neither hf://, http(s):// nor an existing directory")
    return _LocalFetcher(str(root / _rel(req)), req.stall_s), None


def _pinned_first(req: DownloadRequest) -> None:
    """With ``release_check``: the release must pin this (split, size), checked before anything is fetched."""
    from .release import load_release, release_entry

    if not req.release_check:
        return
    try:
        release_entry(load_release(req.version.split("+")[0], req.release_file), req.split, req.size)
    except ScodError as exc:
        raise DownloadError(f"{exc}; nothing to check a download against: pass --no-release-check to download it "
                            "checked against its own manifest only") from None


def _fetch_manifest(fetcher: _Fetcher, req: DownloadRequest, out: Path) -> tuple[dict, list[tuple[Path, dict]]]:
    part = _no_link(out / ".manifest.json.part")
    try:
        fetcher.fetch(MANIFEST, part, MANIFEST_CAP)
        raw = part.read_bytes()
    finally:
        part.unlink(missing_ok=True)
    try:
        doc = json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise DownloadError(f"the source's manifest.json is not valid JSON ({type(exc).__name__})") from None
    try:
        doc = check_manifest_doc(doc, "the source's manifest.json")
    except SplitError as exc:
        raise DownloadError(str(exc)) from None
    return doc, check_manifest(doc, req, out)


def _release_verdict(req: DownloadRequest, out: Path, entries: list[tuple[Path, dict]]) -> str:
    """``verify``'s verdict line for the downloaded split; not the release: its files removed, DownloadError."""
    from .verify import verify_split

    report = verify_split(out, req.release_file)
    if report.verdict == "match":
        return report.lines()[0]
    for dest, _ in entries:
        dest.unlink(missing_ok=True)
    (out / MANIFEST).unlink(missing_ok=True)
    raise DownloadError(f"{req.source} serves files that match their own manifest.json but are not the "
                        f"{req.version} release ({report.lines()[0]}); removed them. Use another source, or "
                        f"scod-bench download --source generate")


def download_split(req: DownloadRequest, progress: bool = True) -> dict[str, Any]:
    """Download and verify; returns {"files": n, "reused": k, "out": path, "release": verdict line or None}."""
    from tqdm import tqdm

    out = Path(req.out)
    _pinned_first(req)
    fetcher, cleanup = _fetcher_for(req)
    try:
        out.mkdir(parents=True, exist_ok=True)
        _no_link(out / MANIFEST).unlink(missing_ok=True)  # present again only once everything verifies
        _no_link(out / "data")
        manifest, entries = _fetch_manifest(fetcher, req, out)
        if (out / "data").is_file():
            raise DownloadError(f"{out / 'data'} is a file, not the shards' folder; remove it and run again")
        reused = 0
        bar = tqdm(total=sum(e["bytes"] for _, e in entries), unit="B", unit_scale=True, disable=not progress,
                   desc=f"{req.version}/{req.split}")
        for dest, entry in entries:
            if _no_link(dest).exists() and verify_file(dest, entry) is None:
                reused += 1
                bar.update(entry["bytes"])
                continue
            _fetch_shard(fetcher, req, dest, entry, bar.update)
        bar.close()
        readme = _no_link(out / ".README.md.part")
        try:
            fetcher.fetch("README.md", readme, README_CAP)
            os.replace(readme, _no_link(out / "README.md"))
        except DownloadError:
            readme.unlink(missing_ok=True)
        manifest = dict(manifest, source="downloaded", downloaded_from=req.source)
        tmp = _no_link(out / ".manifest.json.tmp")
        tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        os.replace(tmp, out / MANIFEST)
        verdict = _release_verdict(req, out, entries) if req.release_check else None
        return {"files": len(entries), "reused": reused, "out": str(out), "release": verdict}
    finally:
        if cleanup is not None:
            shutil.rmtree(cleanup, ignore_errors=True)


def _fetch_shard(fetcher: _Fetcher, req: DownloadRequest, dest: Path, entry: dict,
                 on_bytes: Callable[[int], None]) -> None:
    """Fetch (or finish) one shard into ``<dest>.part``, check it and rename it to ``dest``."""
    if dest.exists():
        dest.unlink()  # a bad file is never left in place as if valid
    _no_link(dest.parent).mkdir(parents=True, exist_ok=True)
    part = _no_link(dest.with_name(dest.name + ".part"))
    size = entry["bytes"]
    if not (part.exists() and part.stat().st_size == size):  # a complete .part is only checked
        fetcher.fetch(entry["path"], part, size, on_bytes)
    got = part.stat().st_size if part.exists() else 0
    if got < size:
        raise DownloadError(f"{entry['path']}: the transfer ended at {got:,} of {size:,} bytes; kept "
                            f"{part.name}, run the command again to resume")
    problem = verify_file(part, entry)
    if problem:
        part.unlink(missing_ok=True)
        raise DownloadError(f"{entry['path']}: {problem}; the file was removed, run the command again "
                            f"or rebuild with scod-bench generate --split {req.split}")
    os.replace(part, dest)
