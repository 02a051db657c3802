"""Domain randomization of a home's look, for the ``train-dr`` split (pure data; no simulator import).

``randomize_layout`` is a post-pass over a :class:`~scod_bench.sim.layout.HomeLayout` built as usual:
the geometry (rooms, walls, furniture footprints, object placement) stays the layout's, and every
appearance choice is redrawn from continuous ranges with its own random stream, so the splits that do
not randomize are untouched. Per tuple it draws (Tobin et al. 2017):

* a colour per wall, per primitive furniture piece and for the floor, from HSV ranges, and a procedural
  texture per wall and for the floor (plain, checker, stripes, planks, noise, gradient) at a random scale;
* the lighting: ambient level, sun direction, intensity and colour temperature, one to several point
  lights per room at random positions, intensities and colour temperatures;
* the objects: a new colour for the catalogue's randomly coloured families, a texture, and a scale jitter;
  plus primitive distractors of the object set's primitive families on free floor spots;
* the camera: a vertical field of view and small head pan / tilt offsets (``Look``).

Never the generalization factors: the object set, scene families and the 90 degree view stay the spec's.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, replace

import numpy as np

from scod_bench.catalogue import Catalogue, load_catalogue
from scod_bench.core.errors import ConfigError
from scod_bench.core.jsonable import validated_dataclass

from .layout import RGB, HomeLayout, Lighting, _floor_spot_free, _u, sample_object

RANDOMIZED = "randomized"
"""The ``palette`` of a randomized layout."""
PATTERNS = ("plain", "checker", "stripes", "planks", "noise", "gradient")


@dataclass(frozen=True)
class Randomization:
    """Ranges of the randomized look. Colours are HSV in [0, 1]; lengths in m; angles in degrees or rad."""

    saturation: tuple[float, float] = (0.0, 0.8)
    """HSV saturation of walls, floor and furniture."""
    value: tuple[float, float] = (0.15, 0.95)
    """HSV value (brightness) of walls, floor and furniture."""
    patterns: tuple[str, ...] = PATTERNS
    """Procedural textures a wall or the floor may get."""
    tile_m: tuple[float, float] = (0.08, 1.2)
    """Texture period (m)."""
    contrast: tuple[float, float] = (0.03, 0.3)
    """Value difference between a texture's two colours."""
    ambient: tuple[float, float] = (0.08, 0.6)
    """Ambient light level (each channel, before tint)."""
    sun: tuple[float, float] = (0.2, 1.4)
    """Directional light intensity."""
    sun_elevation_deg: tuple[float, float] = (20.0, 85.0)
    lights_per_room: tuple[int, int] = (1, 3)
    """Point lights per room (inclusive), at most ``max_point_lights`` in the whole home."""
    max_point_lights: int = 10
    """SAPIEN's shaders light a scene with at most 10 point lights and drop the rest (with a warning)."""
    light_intensity: tuple[float, float] = (1.0, 9.0)
    color_temperature_k: tuple[float, float] = (2700.0, 7500.0)
    """Colour temperature of every light (K)."""
    object_scale: tuple[float, float] = (0.8, 1.25)
    """Factor on each object's size."""
    distractors_per_room: tuple[int, int] = (0, 3)
    """Extra primitive objects per room (inclusive), from the object set's primitive families."""
    fov_deg: tuple[float, float] = (35.0, 60.0)
    """Vertical field of view of the head camera (never the 90 degrees of test-gen)."""
    head_pan_rad: float = 0.1
    """Head pan offset drawn in [-x, x]."""
    head_tilt_rad: float = 0.08
    """Head tilt offset drawn in [-x, x] around the spec's tilt range."""

    def validate(self) -> None:
        bad = [p for p in self.patterns if p not in PATTERNS]
        if bad or not self.patterns:
            raise ConfigError(f"randomization patterns {bad or '[]'} not in {PATTERNS}")
        if not 1 <= self.max_point_lights <= 10:
            raise ConfigError(f"randomization max_point_lights {self.max_point_lights}: SAPIEN lights at most 10")
        if not (20.0 <= self.fov_deg[0] <= self.fov_deg[1] <= 75.0):
            raise ConfigError(f"randomization fov_deg {self.fov_deg} must lie in [20, 75] (90 is test-gen's)")
        for name in ("saturation", "value", "tile_m", "contrast", "ambient", "sun", "sun_elevation_deg",
                     "lights_per_room", "light_intensity", "color_temperature_k", "object_scale",
                     "distractors_per_room"):
            lo, hi = getattr(self, name)
            if lo > hi or lo < 0:
                raise ConfigError(f"randomization {name} {lo, hi}: need 0 <= low <= high")

    @classmethod
    def from_dict(cls, d: dict) -> "Randomization":
        return validated_dataclass(cls, d, "randomization")


@dataclass(frozen=True)
class Look:
    """The camera part of a randomized look: field of view (deg) and head joint offsets (rad)."""

    fov_deg: float
    head_pan: float
    head_tilt_offset: float


def _hsv(rng: np.random.Generator, rz: Randomization) -> RGB:
    return tuple(float(c) for c in colorsys.hsv_to_rgb(rng.uniform(), _u(rng, rz.saturation), _u(rng, rz.value)))


def _pair(rng: np.random.Generator, rz: Randomization, base: RGB) -> tuple[RGB, RGB]:
    """A texture's two colours: ``base`` and a darker or lighter shade of it."""
    d = _u(rng, rz.contrast) * (1 if rng.uniform() < 0.5 else -1)
    return base, tuple(float(min(1.0, max(0.0, c + d))) for c in base)


def kelvin_rgb(k: float) -> RGB:
    """Approximate linear RGB of a black body at ``k`` kelvin, normalised to max 1 (Tanner Helland's fit)."""
    t = k / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * math.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307)
    rgb = np.clip([r, g, b], 1.0, 255.0) / 255.0
    return tuple(float(c) for c in rgb / rgb.max())


def _lighting(rng: np.random.Generator, rz: Randomization, layout: HomeLayout) -> Lighting:
    tint = kelvin_rgb(_u(rng, rz.color_temperature_k))
    amb = _u(rng, rz.ambient)
    sun = _u(rng, rz.sun)
    az, el = rng.uniform(-math.pi, math.pi), math.radians(_u(rng, rz.sun_elevation_deg))
    direction = (-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), -math.sin(el))
    height = max(w.height for w in layout.walls) if layout.walls else 2.5
    lights, colors = [], []
    for x0, y0, x1, y1 in layout.rooms:
        for _ in range(int(rng.integers(rz.lights_per_room[0], rz.lights_per_room[1] + 1))):
            if len(lights) == rz.max_point_lights:
                break
            lights.append((_u(rng, (x0 + 0.2, x1 - 0.2)), _u(rng, (y0 + 0.2, y1 - 0.2)),
                           _u(rng, (1.2, height - 0.15)), _u(rng, rz.light_intensity)))
            colors.append(kelvin_rgb(_u(rng, rz.color_temperature_k)))
    return Lighting(tuple(amb * t for t in tint), direction, tuple(sun * t for t in tint),  # type: ignore[arg-type]
                    tuple(lights), tuple(colors))


def randomize_layout(layout: HomeLayout, rz: Randomization, rng: np.random.Generator,
                     catalogue: Catalogue | None = None) -> tuple[HomeLayout, Look]:
    """``layout`` with a randomized appearance, plus the camera look; a pure function of the inputs."""
    cat = catalogue or load_catalogue()
    walls = tuple(replace(w, color=_hsv(rng, rz), pattern=str(rng.choice(rz.patterns)),
                          tile_m=_u(rng, rz.tile_m), contrast=_u(rng, rz.contrast)) for w in layout.walls)
    furniture = tuple(replace(f, color=_hsv(rng, rz)) for f in layout.furniture)
    floor_color = _pair(rng, rz, _hsv(rng, rz))
    floor_pattern, floor_tile = str(rng.choice(rz.patterns)), _u(rng, rz.tile_m)
    objects = []
    for o in layout.objects:
        fam = cat.object_family(o.family_id)
        color = _hsv(rng, replace(rz, saturation=(0.4, 1.0), value=(0.3, 1.0))) if fam.colors == "random" else o.color
        texture = str(rng.choice(fam.texture)) if fam.kind == "primitive" else o.texture
        objects.append(replace(o, size=o.size * _u(rng, rz.object_scale), color=color, texture=texture))
    objects += _distractors(rng, rz, cat, layout, objects)
    look = Look(_u(rng, rz.fov_deg), _u(rng, (-rz.head_pan_rad, rz.head_pan_rad)),
                _u(rng, (-rz.head_tilt_rad, rz.head_tilt_rad)))
    out = replace(layout, walls=walls, furniture=furniture, objects=tuple(objects), floor_color=floor_color,
                  floor_pattern=floor_pattern, floor_tile_m=floor_tile, lighting=_lighting(rng, rz, layout),
                  palette=RANDOMIZED)
    return out, look


def _distractors(rng, rz: Randomization, cat: Catalogue, layout: HomeLayout, objects: list) -> list:
    primitive = [f for f in cat.object_set(layout.config.object_set) if cat.object_family(f).kind == "primitive"]
    if not primitive:
        return []
    sub = replace(cat, object_sets={**cat.object_sets, "_primitive": tuple(primitive)})
    out: list = []
    obstacles = layout.obstacles()
    for x0, y0, x1, y1 in layout.rooms:
        for _ in range(int(rng.integers(rz.distractors_per_room[0], rz.distractors_per_room[1] + 1))):
            obj = sample_object(rng, sub, "_primitive", f"object-{len(objects) + len(out)}")
            for _ in range(20):
                x, y = _u(rng, (x0 + 0.3, x1 - 0.3)), _u(rng, (y0 + 0.3, y1 - 0.3))
                if _floor_spot_free(x, y, obj.radius, obstacles, objects + out):
                    out.append(obj.moved_to(x, y, 0.0, obj.yaw, "floor"))
                    break
    return out
