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
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .manifest import DownloadError, safe_member, verify_file

DEFAULT_SOURCE = "hf://scod-bench/scod-bench"


@dataclass(frozen=True)
class DownloadRequest:
    split: str
    version: str
    size: str
    out: Path
    source: str = DEFAULT_SOURCE
    endpoint: str | None = None  # Hub endpoint override


def _rel(req: DownloadRequest) -> str:
    return f"{req.version}/{req.size}/{req.split}"


def check_manifest(m: dict[str, Any], req: DownloadRequest, out: Path) -> list[tuple[Path, dict]]:
    """Validate a manifest for ``req``; returns (destination, entry) per data file."""
    for key, want in (("dataset", "scod-bench"), ("version", req.version), ("split", req.split)):
        if m.get(key) != want:
            raise DownloadError(f"manifest {key} is {m.get(key)!r}, expected {want!r}: wrong source or split")
    files = m.get("files")
    if not isinstance(files, list) or not files:
        raise DownloadError("manifest lists no files")
    return [(safe_member(out, f["path"]), f) for f in files]


class _Fetcher:
    """Copies one relative path of the source to a local file."""

    def __init__(self, base: str):
        self.base = base

    def fetch(self, rel: str, dest: Path) -> None:
        raise NotImplementedError


class _LocalFetcher(_Fetcher):
    def fetch(self, rel: str, dest: Path) -> None:
        src = Path(self.base) / rel
        if not src.exists():
            raise DownloadError(f"{src} is missing from the source")
        shutil.copyfile(src, dest)


class _HttpFetcher(_Fetcher):
    def fetch(self, rel: str, dest: Path) -> None:
        url = self.base.rstrip("/") + "/" + rel
        have = dest.stat().st_size if dest.exists() else 0
        headers = {"Range": f"bytes={have}-"} if have else {}
        try:
            with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=60) as resp:
                mode = "ab" if have and resp.status == 206 else "wb"  # 200: server ignored the range
                with open(dest, mode) as f:
                    shutil.copyfileobj(resp, f, 1 << 20)
        except urllib.error.HTTPError as exc:
            if exc.code == 416 and have:  # already complete
                return
            raise DownloadError(f"{url}: HTTP {exc.code}") from exc
        except (urllib.error.URLError, OSError) as exc:
            raise DownloadError(f"{url}: {exc}") from exc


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
        return _LocalFetcher(str(root / _rel(req))), root
    if src.startswith(("http://", "https://")):
        return _HttpFetcher(src.rstrip("/") + "/" + _rel(req)), None
    root = Path(src)
    if not root.is_dir():
        raise DownloadError(f"source '{src}' is neither hf://, http(s):// nor an existing directory")
    return _LocalFetcher(str(root / _rel(req))), None


def download_split(req: DownloadRequest, progress: bool = True) -> dict[str, Any]:
    """Download and verify; returns {"files": n, "reused": k, "out": path}."""
    from tqdm import tqdm

    out = Path(req.out)
    fetcher, cleanup = _fetcher_for(req)
    out.mkdir(parents=True, exist_ok=True)
    (out / "manifest.json").unlink(missing_ok=True)  # present again only once everything verifies
    try:
        tmp_manifest = out / ".manifest.json.part"
        fetcher.fetch("manifest.json", tmp_manifest)
        try:
            manifest = json.loads(tmp_manifest.read_text())
        except json.JSONDecodeError as exc:
            raise DownloadError(f"the source's manifest.json is not valid JSON ({exc})") from exc
        finally:
            tmp_manifest.unlink(missing_ok=True)
        entries = check_manifest(manifest, req, out)
        reused = 0
        bar = tqdm(total=sum(e["bytes"] for _, e in entries), unit="B", unit_scale=True, disable=not progress,
                   desc=f"{req.version}/{req.split}")
        for dest, entry in entries:
            if dest.exists() and verify_file(dest, entry) is None:
                reused += 1
                bar.update(entry["bytes"])
                continue
            if dest.exists():
                dest.unlink()  # a bad file is never left in place as if valid
            dest.parent.mkdir(parents=True, exist_ok=True)
            part = dest.with_name(dest.name + ".part")
            fetcher.fetch(entry["path"], part)
            problem = verify_file(part, entry)
            if problem:
                part.unlink(missing_ok=True)
                raise DownloadError(f"{entry['path']}: {problem}; the file was removed, run the command again "
                                    f"or rebuild with scod-bench generate --split {req.split}")
            os.replace(part, dest)
            bar.update(entry["bytes"])
        bar.close()
        try:
            fetcher.fetch("README.md", out / ".README.md.part")
            os.replace(out / ".README.md.part", out / "README.md")
        except DownloadError:
            (out / ".README.md.part").unlink(missing_ok=True)
        manifest = dict(manifest, source="downloaded", downloaded_from=req.source)
        tmp = out / ".manifest.json.tmp"
        tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        os.replace(tmp, out / "manifest.json")
        return {"files": len(entries), "reused": reused, "out": str(out)}
    finally:
        if cleanup is not None:
            shutil.rmtree(cleanup, ignore_errors=True)
