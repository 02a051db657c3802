"""The catalogue: what can appear in a scene, as data with ids.

Scene families, palettes, furniture types and object families live in JSON files
under ``scod_bench/catalogue/`` so that splits can partition them into seen and
unseen sets without touching code. This module only loads and validates them;
it does not import the simulator.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

from scod_bench.core.errors import CatalogueError

Range = tuple[float, float]
RGB = tuple[float, float, float]


@dataclass(frozen=True)
class SurfaceStyle:
    """A floor or wall look: ``pattern`` in plain|checker|stripes|planks, two colours, period in m."""

    pattern: str
    colors: tuple[RGB, RGB]
    tile_m: float


@dataclass(frozen=True)
class Palette:
    id: str
    floor: SurfaceStyle
    wall: SurfaceStyle
    furniture: tuple[RGB, ...]
    ambient: Range  # ambient light intensity range
    sun: Range  # directional light intensity range
    warmth: Range  # red/blue balance multiplier range


@dataclass(frozen=True)
class FurnitureType:
    id: str
    kind: str  # "mesh" | "primitive"
    size_m: tuple[Range, Range, Range]  # depth, width, height ranges (m)
    top: bool  # whether objects may stand on its top
    file: str | None = None  # mesh path relative to the mani_skill package
    up_axis: str = "z"
    yaw_offset: float = 0.0  # rad, rotates the mesh so its depth is along +x
    parts: str | None = None  # primitive recipe name
    solid_base: bool = True  # reaches the floor: a low arm sweep is blocked by it


@dataclass(frozen=True)
class SceneFamily:
    id: str
    grid: tuple[tuple[int, int], tuple[int, int]]  # (min rows, min cols), (max rows, max cols)
    room_m: Range
    wall_height_m: float
    wall_thickness_m: float
    door_width_m: Range
    furniture_per_room: tuple[int, int]
    furniture: tuple[str, ...]
    floor_objects_per_room: tuple[int, int]
    top_objects_per_piece: tuple[int, int]


@dataclass(frozen=True)
class ObjectFamily:
    id: str
    kind: str  # "primitive" | "mesh"
    size_m: Range  # largest extent (m)
    density_kg_m3: float
    fill: float  # fraction of the bounding box that is solid, for the mass
    colors: str  # "random" | "mesh"
    shape: str | None = None
    file: str | None = None
    up_axis: str = "z"
    texture: tuple[str, ...] = ("plain",)
    proportions: tuple[float, float, float] | None = None  # mesh extents / largest extent


@dataclass(frozen=True)
class Catalogue:
    palettes: dict[str, Palette]
    furniture: dict[str, FurnitureType]
    families: dict[str, SceneFamily]
    objects: dict[str, ObjectFamily]
    object_sets: dict[str, tuple[str, ...]]

    def palette(self, pid: str) -> Palette:
        return _lookup(self.palettes, pid, "palette")

    def family(self, fid: str) -> SceneFamily:
        return _lookup(self.families, fid, "scene family")

    def furniture_type(self, fid: str) -> FurnitureType:
        return _lookup(self.furniture, fid, "furniture type")

    def object_family(self, oid: str) -> ObjectFamily:
        return _lookup(self.objects, oid, "object family")

    def object_set(self, sid: str) -> tuple[str, ...]:
        return _lookup(self.object_sets, sid, "object set")


def _lookup(table: dict[str, Any], key: str, what: str) -> Any:
    if key not in table:
        known = ", ".join(sorted(table))
        raise CatalogueError(f"unknown {what} '{key}'; known: {known}")
    return table[key]


def _read(name: str) -> dict[str, Any]:
    text = resources.files("scod_bench.catalogue").joinpath(name).read_text()
    return json.loads(text)


def _rng(v: list[float]) -> Range:
    return (float(v[0]), float(v[1]))


def _style(d: dict[str, Any]) -> SurfaceStyle:
    c = d["colors"]
    return SurfaceStyle(d["pattern"], (tuple(c[0]), tuple(c[1])), float(d["tile_m"]))


def _palettes(d: dict[str, Any]) -> dict[str, Palette]:
    out = {}
    for pid, p in d["palettes"].items():
        light = p["light"]
        out[pid] = Palette(
            pid, _style(p["floor"]), _style(p["wall"]), tuple(tuple(c) for c in p["furniture"]),
            _rng(light["ambient"]), _rng(light["sun"]), _rng(light["warmth"]),
        )
    return out


def _furniture(d: dict[str, Any]) -> dict[str, FurnitureType]:
    out = {}
    for fid, f in d["furniture"].items():
        out[fid] = FurnitureType(
            fid, f["kind"], tuple(_rng(r) for r in f["size_m"]), bool(f["top"]),
            f.get("file"), f.get("up_axis", "z"), float(f.get("yaw_offset", 0.0)), f.get("parts"),
            bool(f.get("solid_base", True)),
        )
    return out


def _families(d: dict[str, Any]) -> dict[str, SceneFamily]:
    out = {}
    for fid, f in d["families"].items():
        g = f["grid"]
        out[fid] = SceneFamily(
            fid, ((g[0][0], g[0][1]), (g[1][0], g[1][1])), _rng(f["room_m"]),
            float(f["wall_height_m"]), float(f["wall_thickness_m"]), _rng(f["door_width_m"]),
            tuple(f["furniture_per_room"]), tuple(f["furniture"]),
            tuple(f["floor_objects_per_room"]), tuple(f["top_objects_per_piece"]),
        )
    return out


def _objects(d: dict[str, Any]) -> dict[str, ObjectFamily]:
    out = {}
    for oid, o in d["families"].items():
        out[oid] = ObjectFamily(
            oid, o["kind"], _rng(o["size_m"]), float(o["density_kg_m3"]), float(o["fill"]),
            o["colors"], o.get("shape"), o.get("file"), o.get("up_axis", "z"),
            tuple(o.get("texture", ["plain"])),
            tuple(o["proportions"]) if "proportions" in o else None,
        )
    return out


def _validate(cat: Catalogue) -> None:
    for fam in cat.families.values():
        for fid in fam.furniture:
            if fid not in cat.furniture:
                raise CatalogueError(f"scene family '{fam.id}' names unknown furniture '{fid}'")
    for sid, members in cat.object_sets.items():
        for oid in members:
            if oid not in cat.objects:
                raise CatalogueError(f"object set '{sid}' names unknown object family '{oid}'")


@lru_cache(maxsize=1)
def load_catalogue() -> Catalogue:
    """Load and validate the embedded catalogue (cached)."""
    objs = _read("objects.json")
    cat = Catalogue(
        palettes=_palettes(_read("palettes.json")),
        furniture=_furniture(_read("furniture.json")),
        families=_families(_read("scene_families.json")),
        objects=_objects(objs),
        object_sets={k: tuple(v) for k, v in objs["sets"].items()},
    )
    _validate(cat)
    return cat
