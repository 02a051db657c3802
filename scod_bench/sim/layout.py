"""Procedural home layouts as plain data (no simulator import).

A :class:`HomeLayout` is a pure function of a :class:`SceneConfig`: a grid of
rooms with walls and doorways, furniture against the walls, movable objects on
the floor and on furniture tops, palette and lighting. ``sim.assets`` turns it
into SAPIEN actors. Units: metres, radians; world frame z up, floor at z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from scod_bench.catalogue import Catalogue, SceneFamily, load_catalogue
from scod_bench.core.errors import ConfigError
from scod_bench.core.seeding import rng_for

RGB = tuple[float, float, float]

SEEN_PALETTES = ("oak-cream", "slate-mint")
UNSEEN_PALETTES = ("terracotta-white", "concrete-navy")


@dataclass(frozen=True)
class SceneConfig:
    """What to build: every field is an id or an integer, so a layout is reproducible."""

    family: str = "apartment"
    """Scene family id (``catalogue/scene_families.json``)."""
    scene_seed: int = 0
    """Layout seed within the family."""
    palettes: tuple[str, ...] = SEEN_PALETTES
    """Palette ids the scene may draw from."""
    object_set: str = "set-a"
    """Object set id (``catalogue/objects.json``) movable objects are drawn from."""


@dataclass(frozen=True)
class Rect:
    """An oriented rectangle footprint on the floor: centre (m), yaw (rad), half extents (m)."""

    cx: float
    cy: float
    yaw: float
    hx: float
    hy: float

    def corners(self) -> np.ndarray:
        """4x2 float array of corner coordinates (m), counter-clockwise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * [self.hx, self.hy]
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + [self.cx, self.cy]

    def distance_to(self, x: float, y: float) -> float:
        """Distance (m) from a point to the rectangle (0 inside)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.cx, y - self.cy
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        ox, oy = max(abs(lx) - self.hx, 0.0), max(abs(ly) - self.hy, 0.0)
        return math.hypot(ox, oy)

    def faces(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """Each side as (midpoint xy, outward unit normal xy, half length m)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        ax, ay = np.array([c, s]), np.array([-s, c])
        ctr = np.array([self.cx, self.cy])
        return [
            (ctr + ax * self.hx, ax, self.hy),
            (ctr - ax * self.hx, -ax, self.hy),
            (ctr + ay * self.hy, ay, self.hx),
            (ctr - ay * self.hy, -ay, self.hx),
        ]


@dataclass(frozen=True)
class WallSpec:
    """An axis-aligned wall box: centre xy (m), half extents (m), height (m)."""

    name: str
    rect: Rect
    height: float
    color: RGB
    exterior: bool
    pattern: str | None = None
    """Texture of this wall (``sim.randomize``); None: the layout's ``wall_pattern``."""
    tile_m: float | None = None
    """Texture period (m); None: the layout's ``wall_tile_m``."""
    contrast: float | None = None
    """Value step to the texture's second colour; None: 0.06 darker."""


@dataclass(frozen=True)
class FurnitureSpec:
    """A static piece: footprint (local +x points into the room), size (depth, width, height) m."""

    name: str
    type_id: str
    rect: Rect
    height: float
    color: RGB
    room: int


@dataclass(frozen=True)
class ObjectSpec:
    """A movable object. Pose: bottom centre at (x, y, z) m, yaw rad about z."""

    name: str
    family_id: str
    size: float  # largest extent, m
    aspect: tuple[float, float, float]  # extents relative to size (x, y, z), max is 1
    color: RGB
    texture: str
    x: float
    y: float
    z: float
    yaw: float
    support: str  # "floor" or a furniture name

    @property
    def height(self) -> float:
        """Height (m) when standing as built."""
        return self.size * self.aspect[2]

    @property
    def radius(self) -> float:
        """Footprint radius (m) used for overlap checks."""
        return 0.5 * self.size * max(self.aspect[0], self.aspect[1])

    def moved_to(self, x: float, y: float, z: float, yaw: float, support: str) -> "ObjectSpec":
        return replace(self, x=x, y=y, z=z, yaw=yaw, support=support)


@dataclass(frozen=True)
class Lighting:
    ambient: RGB
    sun_direction: tuple[float, float, float]
    sun_color: RGB
    room_lights: tuple[tuple[float, float, float, float], ...]  # x, y, z (m), intensity
    room_light_colors: tuple[RGB, ...] = ()
    """Colour per room light (``sim.randomize``); empty: white."""


@dataclass(frozen=True)
class HomeLayout:
    """A full home. ``rooms`` are (x0, y0, x1, y1) interior rectangles (m)."""

    config: SceneConfig
    palette: str
    rooms: tuple[tuple[float, float, float, float], ...]
    walls: tuple[WallSpec, ...]
    furniture: tuple[FurnitureSpec, ...]
    objects: tuple[ObjectSpec, ...]
    lighting: Lighting
    floor_color: tuple[RGB, RGB]
    floor_pattern: str
    floor_tile_m: float
    wall_pattern: str
    wall_tile_m: float
    extent: tuple[float, float, float, float] = field(default=(0.0, 0.0, 0.0, 0.0))

    def obstacles(self) -> list[Rect]:
        """Footprints of every immovable thing (walls and furniture)."""
        return [w.rect for w in self.walls] + [f.rect for f in self.furniture]

    def with_objects(self, objects: tuple[ObjectSpec, ...]) -> "HomeLayout":
        return replace(self, objects=objects)

    def room_of(self, x: float, y: float) -> int | None:
        for i, (x0, y0, x1, y1) in enumerate(self.rooms):
            if x0 <= x <= x1 and y0 <= y <= y1:
                return i
        return None


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def _i(rng: np.random.Generator, r: tuple[int, int]) -> int:
    return int(rng.integers(r[0], r[1] + 1))


def _jitter(rng: np.random.Generator, c: RGB, amount: float = 0.04) -> RGB:
    return tuple(float(np.clip(v + rng.uniform(-amount, amount), 0, 1)) for v in c)  # type: ignore


def _grid(rng: np.random.Generator, fam: SceneFamily) -> tuple[list[float], list[float]]:
    (r0, c0), (r1, c1) = fam.grid
    rows, cols = _i(rng, (r0, r1)), _i(rng, (c0, c1))
    xs, ys = [0.0], [0.0]
    for _ in range(cols):
        xs.append(xs[-1] + _u(rng, fam.room_m))
    for _ in range(rows):
        ys.append(ys[-1] + _u(rng, fam.room_m))
    return xs, ys


def _wall_run(
    name: str, axis: str, fixed: float, a: float, b: float, t: float, door: tuple[float, float] | None
) -> list[tuple[str, Rect]]:
    """Wall pieces along one grid line from a to b, leaving an optional door gap (lo, hi)."""
    spans = [(a, b)] if door is None else [(a, door[0]), (door[1], b)]
    out = []
    for k, (lo, hi) in enumerate(spans):
        if hi - lo < 0.05:
            continue
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        if axis == "x":  # wall runs along x at y = fixed
            rect = Rect(mid, fixed, 0.0, half, t / 2)
        else:
            rect = Rect(fixed, mid, 0.0, t / 2, half)
        out.append((f"{name}-{k}", rect))
    return out


def _walls(rng, fam: SceneFamily, xs, ys, color: RGB) -> tuple[list[WallSpec], list[tuple[float, float, str, float]]]:
    """Walls of the room grid and the door gaps as (centre along line, width, axis, fixed)."""
    t, h = fam.wall_thickness_m, fam.wall_height_m
    pieces: list[tuple[str, Rect, bool]] = []
    doors = []
    ext = t / 2
    for j, y in enumerate(ys):  # lines along x
        exterior = j in (0, len(ys) - 1)
        for i in range(len(xs) - 1):
            a, b = xs[i] - (ext if i == 0 else 0), xs[i + 1] + (ext if i == len(xs) - 2 else 0)
            door = None
            if not exterior:
                w = _u(rng, fam.door_width_m)
                c = _u(rng, (xs[i] + 0.4 + w / 2, xs[i + 1] - 0.4 - w / 2))
                door = (c - w / 2, c + w / 2)
                doors.append((c, w, "x", y))
            pieces += [(n, r, exterior) for n, r in _wall_run(f"wall-h{j}-{i}", "x", y, a, b, t, door)]
    for i, x in enumerate(xs):  # lines along y
        exterior = i in (0, len(xs) - 1)
        for j in range(len(ys) - 1):
            a, b = ys[j] + t / 2, ys[j + 1] - t / 2
            door = None
            if not exterior:
                w = _u(rng, fam.door_width_m)
                c = _u(rng, (ys[j] + 0.4 + w / 2, ys[j + 1] - 0.4 - w / 2))
                door = (c - w / 2, c + w / 2)
                doors.append((c, w, "y", x))
            pieces += [(n, r, exterior) for n, r in _wall_run(f"wall-v{i}-{j}", "y", x, a, b, t, door)]
    return [WallSpec(n, r, h, color, e) for n, r, e in pieces], doors


def _near_door(x: float, y: float, doors, margin: float) -> bool:
    for c, w, axis, fixed in doors:
        px, py = (c, fixed) if axis == "x" else (fixed, c)
        if math.hypot(x - px, y - py) < w / 2 + margin:
            return True
    return False


def _place_furniture(rng, cat: Catalogue, fam: SceneFamily, room: int, box, doors, colors, taken: list[Rect]):
    x0, y0, x1, y1 = box
    out: list[FurnitureSpec] = []
    n = _i(rng, fam.furniture_per_room)
    t = fam.wall_thickness_m / 2
    for k in range(n):
        ftype = cat.furniture_type(fam.furniture[int(rng.integers(len(fam.furniture)))])
        d, w, h = (_u(rng, r) for r in ftype.size_m)
        for _ in range(20):
            side = int(rng.integers(4))  # 0: west wall, 1: east, 2: south, 3: north
            along_lo, along_hi = (y0, y1) if side < 2 else (x0, x1)
            if along_hi - along_lo < w + 0.2:
                continue
            a = _u(rng, (along_lo + t + w / 2 + 0.05, along_hi - t - w / 2 - 0.05))
            if side == 0:
                cx, cy, yaw = x0 + t + d / 2 + 0.01, a, 0.0
            elif side == 1:
                cx, cy, yaw = x1 - t - d / 2 - 0.01, a, math.pi
            elif side == 2:
                cx, cy, yaw = a, y0 + t + d / 2 + 0.01, math.pi / 2
            else:
                cx, cy, yaw = a, y1 - t - d / 2 - 0.01, -math.pi / 2
            rect = Rect(cx, cy, yaw, d / 2, w / 2)
            if any(_near_door(*c, doors, 0.25) for c in rect.corners()) or _near_door(cx, cy, doors, 0.3):
                continue
            if any(_rects_overlap(rect, o, 0.15) for o in taken):
                continue
            color = colors[int(rng.integers(len(colors)))]
            out.append(FurnitureSpec(f"furniture-{room}-{k}-{ftype.id}", ftype.id, rect, h, _jitter(rng, color), room))
            taken.append(rect)
            break
    return out


def _rects_overlap(a: Rect, b: Rect, margin: float) -> bool:
    """Conservative overlap test through bounding circles and corner containment."""
    ra, rb = math.hypot(a.hx, a.hy), math.hypot(b.hx, b.hy)
    if math.hypot(a.cx - b.cx, a.cy - b.cy) > ra + rb + margin:
        return False
    for p in a.corners():
        if b.distance_to(*p) < margin:
            return True
    for p in b.corners():
        if a.distance_to(*p) < margin:
            return True
    return a.distance_to(b.cx, b.cy) < margin or b.distance_to(a.cx, a.cy) < margin


def _random_color(rng: np.random.Generator) -> RGB:
    hue = rng.uniform(0, 1)
    sat, val = rng.uniform(0.55, 0.95), rng.uniform(0.55, 0.95)
    i = int(hue * 6) % 6
    f = hue * 6 - int(hue * 6)
    p, q, t = val * (1 - sat), val * (1 - f * sat), val * (1 - (1 - f) * sat)
    rgb = [(val, t, p), (q, val, p), (p, val, t), (p, q, val), (t, p, val), (val, p, q)][i]
    return tuple(float(c) for c in rgb)  # type: ignore


def sample_object(rng: np.random.Generator, cat: Catalogue, object_set: str, name: str) -> ObjectSpec:
    """A new object of a random family in ``object_set``, posed at the origin."""
    members = cat.object_set(object_set)
    fam = cat.object_family(members[int(rng.integers(len(members)))])
    size = _u(rng, fam.size_m)
    if fam.kind == "primitive":
        aspect = _primitive_aspect(rng, fam.shape or "box")
    else:
        aspect = fam.proportions or (1.0, 1.0, 1.0)  # meshes keep their own proportions
    color = _random_color(rng) if fam.colors == "random" else (1.0, 1.0, 1.0)
    texture = fam.texture[int(rng.integers(len(fam.texture)))]
    return ObjectSpec(name, fam.id, size, aspect, color, texture, 0.0, 0.0, 0.0, float(rng.uniform(-math.pi, math.pi)), "floor")


def _primitive_aspect(rng: np.random.Generator, shape: str) -> tuple[float, float, float]:
    if shape == "box":
        a = sorted([1.0, rng.uniform(0.5, 1.0), rng.uniform(0.5, 1.0)], reverse=True)
        return (a[0], a[1], a[2]) if rng.uniform() < 0.5 else (a[1], a[2], a[0])
    if shape in ("cylinder", "mug"):
        r = rng.uniform(0.5, 1.0)
        return (r, r, 1.0) if rng.uniform() < 0.6 else (1.0, 1.0, r)
    if shape == "capsule":
        return (1.0, rng.uniform(0.35, 0.55), rng.uniform(0.35, 0.55))
    if shape == "dumbbell":
        r = rng.uniform(0.35, 0.5)
        return (1.0, r, r)
    return (1.0, 1.0, 1.0)  # sphere


def _floor_spot_free(x, y, radius, obstacles: list[Rect], objects: list[ObjectSpec], margin=0.05) -> bool:
    if any(o.distance_to(x, y) < radius + margin for o in obstacles):
        return False
    return all(math.hypot(x - o.x, y - o.y) > radius + o.radius + margin for o in objects)


def _place_objects(rng, cat, cfg: SceneConfig, fam: SceneFamily, rooms, furniture, obstacles, doors):
    objects: list[ObjectSpec] = []
    for x0, y0, x1, y1 in rooms:
        for _ in range(_i(rng, fam.floor_objects_per_room)):
            obj = sample_object(rng, cat, cfg.object_set, f"object-{len(objects)}")
            for _ in range(30):
                x, y = _u(rng, (x0 + 0.3, x1 - 0.3)), _u(rng, (y0 + 0.3, y1 - 0.3))
                if _floor_spot_free(x, y, obj.radius, obstacles, objects) and not _near_door(x, y, doors, 0.2):
                    objects.append(obj.moved_to(x, y, 0.0, obj.yaw, "floor"))
                    break
    for f in furniture:
        if not cat.furniture_type(f.type_id).top:
            continue
        for _ in range(_i(rng, fam.top_objects_per_piece)):
            obj = sample_object(rng, cat, cfg.object_set, f"object-{len(objects)}")
            r = f.rect
            if min(r.hx, r.hy) < obj.radius + 0.08:
                continue
            for _ in range(20):
                lx, ly = _u(rng, (-r.hx + obj.radius + 0.05, r.hx - obj.radius - 0.05)), _u(
                    rng, (-r.hy + obj.radius + 0.05, r.hy - obj.radius - 0.05))
                c, s = math.cos(r.yaw), math.sin(r.yaw)
                x, y = r.cx + c * lx - s * ly, r.cy + s * lx + c * ly
                same_top = [o for o in objects if o.support == f.name]
                if all(math.hypot(x - o.x, y - o.y) > obj.radius + o.radius + 0.03 for o in same_top):
                    objects.append(obj.moved_to(x, y, f.height, obj.yaw, f.name))
                    break
    return objects


def _lighting(rng, pal, rooms, height: float) -> Lighting:
    warm = _u(rng, pal.warmth)
    amb = _u(rng, pal.ambient)
    sun = _u(rng, pal.sun)
    az, el = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(40), math.radians(75))
    direction = (-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), -math.sin(el))
    tint = (warm, 1.0, 2.0 - warm)
    lights = []
    for x0, y0, x1, y1 in rooms:
        lights.append((0.5 * (x0 + x1), 0.5 * (y0 + y1), height - 0.2, float(rng.uniform(2.0, 6.0))))
    return Lighting(
        tuple(amb * t for t in tint), direction, tuple(sun * t for t in tint), tuple(lights)  # type: ignore
    )


def build_layout(cfg: SceneConfig, catalogue: Catalogue | None = None) -> HomeLayout:
    """The home for ``cfg``: a pure function of its fields (raises CatalogueError on unknown ids)."""
    cat = catalogue or load_catalogue()
    fam = cat.family(cfg.family)
    if not cfg.palettes:
        raise ConfigError("SceneConfig.palettes is empty; name at least one palette id")
    for p in cfg.palettes:
        cat.palette(p)
    cat.object_set(cfg.object_set)
    if cfg.scene_seed < 0:
        raise ConfigError(f"scene seed must be >= 0, got {cfg.scene_seed}")
    rng = rng_for("layout", cfg.family, cfg.scene_seed, "|".join(cfg.palettes), cfg.object_set)
    pal = cat.palette(cfg.palettes[int(rng.integers(len(cfg.palettes)))])
    xs, ys = _grid(rng, fam)
    wall_color = _jitter(rng, pal.wall.colors[0], 0.03)
    walls, doors = _walls(rng, fam, xs, ys, wall_color)
    t = fam.wall_thickness_m / 2
    rooms = tuple(
        (xs[i] + t, ys[j] + t, xs[i + 1] - t, ys[j + 1] - t) for j in range(len(ys) - 1) for i in range(len(xs) - 1)
    )
    taken: list[Rect] = []
    furniture: list[FurnitureSpec] = []
    for ri, box in enumerate(rooms):
        furniture += _place_furniture(rng, cat, fam, ri, box, doors, pal.furniture, taken)
    obstacles = [w.rect for w in walls] + [f.rect for f in furniture]
    objects = _place_objects(rng, cat, cfg, fam, rooms, furniture, obstacles, doors)
    return HomeLayout(
        config=cfg, palette=pal.id, rooms=rooms, walls=tuple(walls), furniture=tuple(furniture),
        objects=tuple(objects), lighting=_lighting(rng, pal, rooms, fam.wall_height_m),
        floor_color=pal.floor.colors, floor_pattern=pal.floor.pattern, floor_tile_m=pal.floor.tile_m,
        wall_pattern=pal.wall.pattern, wall_tile_m=pal.wall.tile_m,
        extent=(xs[0] - t, ys[0] - t, xs[-1] + t, ys[-1] + t),
    )

