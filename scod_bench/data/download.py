"""Download a split and verify every file against its manifest (no simulator import).

Sources (``--source``):

* ``hf://OWNER/NAME`` (default ``hf://scod-bench/scod-bench``): the Hugging Face Hub
  dataset repo, pinned to the dataset version as revision; ``HF_ENDPOINT`` or
  ``endpoint`` selects another Hub server;
* ``http://`` / ``https://`` base URL of a mirror;
* a local directory.

Every source has the layout ``<root>/<version>/<size>/<split>/`` holding
``manifest.json``, ``README.md`` and ``data/*.parquet``. A download never costs what was there: it fills a
staging folder beside ``--out`` (``.<name>.download``, ``staging_dir``), where each file is downloaded to
``<name>.part``, checked (bytes and sha256) and renamed; then the whole split is checked against the pinned
release for exactly the version, size and split asked for, and only then does the staging folder replace
``--out`` in one rename. On a refusal ``--out`` is as it was and the staging folder is removed, except after
a transfer that can resume (a stall, a dropped connection), whose ``.part`` files stay there for the next
run. Files already verified, in the staging folder or in ``--out``, are reused.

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

from .manifest import MANIFEST_CAP, DownloadError, SplitError, check_manifest_doc, safe_member, verify_file
from .split_format import MANIFEST

DEFAULT_SOURCE = "hf://scod-bench/scod-bench"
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


class ResumableError(DownloadError):
    """A transfer that stopped part-way (stall, dropped connection): its ``.part`` stays for the next run."""


def _rel(req: DownloadRequest) -> str:
    return f"{req.version}/{req.size}/{req.split}"


def staging_dir(out: Path) -> Path:
    """The folder a download of ``out`` fills before it replaces ``out``: ``<parent>/.<name>.download``."""
    out = Path(out)
    return out.parent / f".{out.name}.download"


def check_manifest(m: dict[str, Any], req: DownloadRequest, out: Path) -> list[tuple[Path, dict]]:
    """Validate a manifest for ``req``; returns (destination, entry) per data file."""
    for key, want in (("dataset", "scod-bench"), ("version", req.version), ("split", req.split),
                      ("size_name", req.size)):
        if m.get(key) != want:
            raise DownloadError(f"manifest {key} is {str(m.get(key))[:80]!r}, expected {want!r}: the source "
                                f"serves another split at {_rel(req)}; use another source")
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
                        raise ResumableError(f"{where}: stalled ({got} bytes in the last {self.stall_s:g} s); kept "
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
            if exc.code >= 500:  # the server's trouble, not the file's: what arrived stays for the next run
                raise ResumableError(f"{url}: HTTP {exc.code}; run the command again to resume") from None
            raise DownloadError(f"{url}: HTTP {exc.code}") from None
        except (urllib.error.URLError, http.client.HTTPException, OSError) as exc:
            raise ResumableError(f"{url}: {exc}; what arrived is kept, run the command again to resume") from None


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
    try:  # the whole version: a variant (v1+res256) is checked only against a release that pins it
        release_entry(load_release(req.version, req.release_file), req.split, req.size)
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


def _release_verdict(req: DownloadRequest, staged: Path) -> str:
    """``verify``'s verdict line for the staged split, which must be the pinned (version, size, split) asked
    for, whole; otherwise DownloadError (the caller removes the staging folder)."""
    from .verify import verify_split

    report = verify_split(staged, req.release_file)
    asked = (req.version, req.size, req.split)
    if report.verdict == "match" and report.prefix_of is None and (report.version, report.size_name,
                                                                   report.split) == asked:
        return report.lines()[0]
    raise DownloadError(f"{req.source} serves files that match their own manifest.json but are not the "
                        f"{' '.join(asked)} release split ({report.lines()[0]}); removed them, --out is unchanged. "
                        "Use another source, or scod-bench download --source generate")


def _check_out(out: Path) -> None:
    """``--out`` may be missing, an empty folder or a split directory (it is replaced); nothing else."""
    if out.is_symlink():
        raise DownloadError(f"--out {out} is a symbolic link; give the real folder")
    if out.exists() and not out.is_dir():
        raise DownloadError(f"--out {out} is a file, not a split directory; choose another --out")
    if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST).is_file():
        raise DownloadError(f"--out {out} holds files but no {MANIFEST}: not a split directory; choose an empty "
                            "or new folder (a download replaces --out whole)")


def _stage_shard(fetcher: _Fetcher, req: DownloadRequest, dest: Path, old: Path, entry: dict,
                 on_bytes: Callable[[int], None]) -> bool:
    """Put one verified shard at ``dest`` (staging): already there, taken from ``old`` (the current --out)
    when it verifies, or fetched. True when no byte was fetched."""
    if _no_link(dest).exists() and verify_file(dest, entry) is None:
        on_bytes(entry["bytes"])
        return True
    if old.is_file() and not old.is_symlink() and verify_file(old, entry) is None:
        dest.unlink(missing_ok=True)
        _no_link(dest.parent).mkdir(parents=True, exist_ok=True)
        try:
            os.link(old, dest)
        except OSError:
            shutil.copyfile(old, dest)
        on_bytes(entry["bytes"])
        return True
    _fetch_shard(fetcher, req, dest, entry, on_bytes)
    return False


def _replace(out: Path, staged: Path) -> None:
    """Put ``staged`` at ``out`` by renames: the old split moves aside first and is removed last."""
    if not out.exists():
        os.replace(staged, out)
        return
    aside = out.parent / f".{out.name}.replaced-{os.getpid()}"
    os.replace(out, aside)
    try:
        os.replace(staged, out)
    except OSError:
        os.replace(aside, out)
        raise
    shutil.rmtree(aside, ignore_errors=True)


def download_split(req: DownloadRequest, progress: bool = True) -> dict[str, Any]:
    """Download and verify; returns {"files": n, "reused": k, "out": path, "release": verdict line or None}.
    ``req.out`` is replaced only by a split that passed every check; on a refusal it is unchanged."""
    out = Path(req.out)
    _pinned_first(req)
    _check_out(out)
    staged = _no_link(staging_dir(out))
    if staged.exists() and not staged.is_dir():
        raise DownloadError(f"{staged} is a file; remove it and run again")
    fetcher, cleanup = _fetcher_for(req)
    keep = False
    try:
        staged.mkdir(parents=True, exist_ok=True)
        result = _download_into(fetcher, req, staged, out, progress)
        _replace(out, staged)
        return dict(result, out=str(out))
    except ResumableError:
        keep = True  # the .part files resume on the next run
        raise
    finally:
        if not keep:
            shutil.rmtree(staged, ignore_errors=True)
        if cleanup is not None:
            shutil.rmtree(cleanup, ignore_errors=True)


def _download_into(fetcher: _Fetcher, req: DownloadRequest, staged: Path, out: Path,
                   progress: bool) -> dict[str, Any]:
    """Fill ``staged`` with the verified split (``out``'s verified shards reused) and check the release."""
    from tqdm import tqdm

    _no_link(staged / MANIFEST).unlink(missing_ok=True)  # present again only once everything verifies
    _no_link(staged / "data")
    manifest, entries = _fetch_manifest(fetcher, req, staged)
    if (staged / "data").is_file():
        raise DownloadError(f"{staged / 'data'} is a file, not the shards' folder; remove it and run again")
    reused = 0
    bar = tqdm(total=sum(e["bytes"] for _, e in entries), unit="B", unit_scale=True, disable=not progress,
               desc=f"{req.version}/{req.split}")
    for dest, entry in entries:
        reused += _stage_shard(fetcher, req, dest, out / dest.relative_to(staged), entry, bar.update)
    bar.close()
    readme = _no_link(staged / ".README.md.part")
    try:
        fetcher.fetch("README.md", readme, README_CAP)
        os.replace(readme, _no_link(staged / "README.md"))
    except DownloadError:
        readme.unlink(missing_ok=True)
    manifest = dict(manifest, source="downloaded", downloaded_from=req.source)
    tmp = _no_link(staged / ".manifest.json.tmp")
    tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, staged / MANIFEST)
    verdict = _release_verdict(req, staged) if req.release_check else None
    return {"files": len(entries), "reused": reused, "release": verdict}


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
        raise ResumableError(f"{entry['path']}: the transfer ended at {got:,} of {size:,} bytes; kept "
                            f"{part.name}, run the command again to resume")
    problem = verify_file(part, entry)
    if problem:
        part.unlink(missing_ok=True)
        raise DownloadError(f"{entry['path']}: {problem}; the file was removed, run the command again "
                            f"or rebuild with scod-bench generate --split {req.split}")
    os.replace(part, dest)
