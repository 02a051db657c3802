"""Publish a generated split where ``scod-bench download`` can fetch it (no simulator import).

Destinations (``--to``):

* a local directory ROOT: the split is copied to ``ROOT/<version>/<size>/<split>/``
  (serve ROOT with any static HTTP server and it is a download mirror);
* ``hf://OWNER/NAME`` (or ``--repo-id OWNER/NAME``): the Hugging Face Hub dataset
  repo, uploaded to the same path on ``main``; then the tag named after the
  dataset version (the revision ``download`` pins) is moved to that commit.
  ``endpoint`` or ``$HF_ENDPOINT`` selects another Hub server, the token comes
  from ``$HF_TOKEN`` or the Hub client's login.

Every file is verified against the manifest before anything is published.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ScodError

from .manifest import DownloadError, safe_member, verify_file
from .split_format import CARD, DATA_DIR, MANIFEST

PUBLISHED = (MANIFEST, CARD)


class PublishError(ScodError):
    """A split that cannot be published as it is, or a destination that refuses it."""


@dataclass(frozen=True)
class PublishRequest:
    """What to publish and where."""

    split_dir: Path
    to: str
    endpoint: str | None = None
    overwrite: bool = False
    version: str | None = None
    """If given, the split's dataset version must be this one."""


def _checked_manifest(split_dir: Path) -> tuple[dict[str, Any], list[Path]]:
    mpath = split_dir / MANIFEST
    if not mpath.is_file():
        raise PublishError(f"{split_dir} has no manifest.json; finish it with scod-bench generate first")
    manifest = json.loads(mpath.read_text())
    if manifest.get("size_name") not in ("mini", "full"):
        raise PublishError(f"{split_dir} is a custom size ({manifest.get('size')} tuples); only mini and full "
                           "splits are published (download fetches <version>/<mini|full>/<split>)")
    files = []
    for entry in manifest["files"]:
        try:
            path = safe_member(split_dir, entry["path"])
        except DownloadError as exc:
            raise PublishError(str(exc)) from None
        if not path.is_file():
            raise PublishError(f"{path} is listed in the manifest but missing")
        problem = verify_file(path, entry)
        if problem:
            raise PublishError(f"{path}: {problem}; regenerate the split before publishing")
        files.append(path)
    if not (split_dir / "README.md").is_file():
        raise PublishError(f"{split_dir} has no README.md dataset card; finish it with scod-bench generate first")
    return manifest, files


def relative_root(manifest: dict[str, Any]) -> str:
    return f"{manifest['version']}/{manifest['size_name']}/{manifest['split']}"


def _publish_local(req: PublishRequest, manifest: dict[str, Any], files: list[Path]) -> Path:
    dest = Path(req.to) / relative_root(manifest)
    if dest.exists():
        old = dest / MANIFEST
        if old.is_file() and json.loads(old.read_text()).get("files") == manifest["files"]:
            return dest  # the same split is already there
        if not req.overwrite:
            raise PublishError(f"{dest} already holds a different split; pass --overwrite to replace it")
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        for path in files + [req.split_dir / n for n in PUBLISHED]:
            target = tmp / path.relative_to(req.split_dir)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
        if dest.exists():
            shutil.rmtree(dest)
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dest


def _publish_hub(req: PublishRequest, manifest: dict[str, Any]) -> str:
    from huggingface_hub import HfApi

    repo_id = req.to[len("hf://"):].strip("/")
    if repo_id.count("/") != 1:
        raise PublishError(f"--to {req.to}: expected hf://OWNER/NAME")
    api = HfApi(endpoint=req.endpoint)
    version = manifest["version"]
    try:
        api.create_repo(repo_id, repo_type="dataset", exist_ok=True)
        commit = api.upload_folder(folder_path=str(req.split_dir), path_in_repo=relative_root(manifest),
                                   repo_id=repo_id, repo_type="dataset",
                                   allow_patterns=[MANIFEST, CARD, f"{DATA_DIR}/*.parquet"],
                                   commit_message=f"scod-bench publish {relative_root(manifest)}")
        if version in {t.name for t in api.list_repo_refs(repo_id, repo_type="dataset").tags}:
            api.delete_tag(repo_id, tag=version, repo_type="dataset")
        api.create_tag(repo_id, tag=version, revision=commit.oid, repo_type="dataset",
                       tag_message=f"scod-bench {version}: {relative_root(manifest)} and earlier splits")
    except Exception as exc:  # the Hub client raises many types (HTTP, auth, offline)
        raise PublishError(f"upload to {req.to} failed: {exc}") from exc
    return f"{req.to}@{version}/{relative_root(manifest)}"


def publish_split(req: PublishRequest) -> str:
    """Verify and publish; returns where the split now is."""
    req = replace(req, split_dir=Path(req.split_dir).resolve())
    manifest, files = _checked_manifest(req.split_dir)
    if req.version is not None and manifest["version"] != req.version:
        raise PublishError(f"{req.split_dir} is dataset version {manifest['version']}, not --version {req.version}")
    if req.to.startswith("hf://"):
        return _publish_hub(req, manifest)
    if "://" in req.to:
        raise PublishError(f"--to {req.to}: publish writes to a directory or hf://OWNER/NAME (an HTTP mirror is "
                           "a published directory served by a web server)")
    return str(_publish_local(req, manifest, files))
