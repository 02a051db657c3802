"""Turn a :class:`HomeLayout` into SAPIEN actors inside a ManiSkill scene.

Walls, floor and furniture are static actors (immovable); movable objects are
dynamic actors, one per object, so each has its own segmentation id. Procedural
textures are made in memory (``texture_pixels``) and handed to SAPIEN as arrays.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import mani_skill
import numpy as np
import sapien

from scod_bench.catalogue import Catalogue, FurnitureType, ObjectFamily

from .layout import FurnitureSpec, HomeLayout, ObjectSpec, WallSpec

MANISKILL_DIR = Path(mani_skill.__file__).parent
UNIT_BOX = Path(__file__).with_name("unit_box.obj")
"""The cube [-1, 1]^3 that every box collider is made of (``add_box_collision``)."""
FLOOR_PLANE = sapien.Pose(q=[math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0])
"""A PhysX plane's normal is its +x axis; this pose turns it to +z (the plane z = 0)."""
NON_PORTABLE_SHAPES = ("PhysxCollisionShapeBox", "PhysxCollisionShapeTriangleMesh")
"""Collision shapes the scene never holds. PhysX 5's box-box contact (``pcmContactBoxBox``) and
convex-vs-triangle-mesh contact (``testPolyFaceNormal``) use the approximate SSE instructions
``rcpps``/``rsqrtps``, whose results differ between CPU vendors: a box resting on a box, or an arm
touching a mesh table, would end elsewhere on an AMD CPU than on an Intel one. Boxes are convex
meshes (``add_box_collision``) and mesh furniture collides as one convex hull per mesh part."""
Y_UP_TO_Z_UP = [math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0]  # +90 deg about x
CYL_UPRIGHT = [math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0]  # SAPIEN cylinders lie along x


TEXTURE_CACHE_BYTES = 256 * 2**20
"""Texel bytes kept between scenes for the fixed palettes' textures (their scenes repeat them)."""


class _TextureCache:
    """SAPIEN textures by content key, oldest dropped first past ``TEXTURE_CACHE_BYTES``.

    Inside ``ephemeral_textures`` (a randomized scene, whose textures never recur) the cache holds
    only that scene's textures and is emptied when the block ends, so memory does not grow with the
    number of scenes."""

    def __init__(self) -> None:
        self.items: OrderedDict[str, tuple[sapien.render.RenderTexture2D, int]] = OrderedDict()
        self.nbytes = 0
        self.ephemeral = False

    def get(self, key: str) -> sapien.render.RenderTexture2D | None:
        hit = self.items.get(key)
        if hit is None:
            return None
        self.items.move_to_end(key)
        return hit[0]

    def put(self, key: str, tex: sapien.render.RenderTexture2D, nbytes: int) -> None:
        self.items[key] = (tex, nbytes)
        self.nbytes += nbytes
        while not self.ephemeral and self.nbytes > TEXTURE_CACHE_BYTES and len(self.items) > 1:
            _, (_, n) = self.items.popitem(last=False)
            self.nbytes -= n


_TEXTURES = _TextureCache()


@contextmanager
def ephemeral_textures(enabled: bool = True):
    """Inside the block, textures are kept for this scene only: a randomized scene's textures are
    never reused, so keeping them would grow the renderer's memory with every scene (an 11 GB process
    after 3,400 train-dr tuples, when they went through SAPIEN's image cache). The textures stay
    loaded in the scene's materials."""
    if not enabled:
        yield
        return
    saved = _TEXTURES.items, _TEXTURES.nbytes
    _TEXTURES.items, _TEXTURES.nbytes, _TEXTURES.ephemeral = OrderedDict(), 0, True
    try:
        yield
    finally:
        _TEXTURES.items, _TEXTURES.nbytes = saved
        _TEXTURES.ephemeral = False


def _period(pattern: str, px: int) -> tuple[int, int]:
    """(rows, columns) after which ``pattern``'s selector repeats exactly; 0 = not periodic."""
    half = max(1, px // 2)
    return {"checker": (2 * px, 2 * px), "stripes": (1, 2 * half), "planks": (6 * half, 2 * px),
            "gradient": (1, px), "plain": (1, 1)}.get(pattern, (0, 0))


def _selector(pattern: str, h: int, w: int, px: int) -> np.ndarray:
    """Which texels take the second colour, (h, w) bool, from the pattern's definition per texel."""
    yy, xx = np.mgrid[0:h, 0:w]
    if pattern == "checker":
        return ((xx // px) + (yy // px)) % 2 == 1
    if pattern == "stripes":
        return (xx // (px // 2)) % 2 == 1
    if pattern == "planks":
        row = yy // (px // 2)
        sel = ((xx + (row % 3) * px // 3) // px + row) % 2 == 1
        return sel | ((yy % (px // 2)) == 0)
    return np.zeros((h, w), bool)


def texture_pixels(pattern: str, colors, nx: int, ny: int, px: int = 32) -> np.ndarray:
    """The texels of ``nx`` x ``ny`` pattern periods (``px`` pixels each): (ny*px, nx*px, 4) uint8 RGBA,
    alpha 255. A periodic pattern is computed over one period and tiled (the same texels as computing
    every one: each is a function of its position modulo the period); ``noise`` is computed whole."""
    nx, ny = max(1, nx), max(1, ny)
    c0 = np.array(colors[0]) * 255
    c1 = np.array(colors[1]) * 255
    h, w = ny * px, nx * px
    th, tw = _period(pattern, px)
    th, tw = (min(th, h), min(tw, w)) if th else (h, w)
    if pattern in ("noise", "gradient"):
        key = hashlib.sha256(repr((pattern, colors, nx, ny, px)).encode()).hexdigest()[:20]
        tile = _blend_texture(pattern, c0, c1, th, tw, px, key, full=(h, w))
    else:
        tile = np.where(_selector(pattern, th, tw, px)[..., None], c1, c0).astype(np.uint8)
    rgba = np.empty((th, tw, 4), np.uint8)
    rgba[..., :3], rgba[..., 3] = tile, 255
    if (th, tw) != (h, w):
        rgba = np.tile(rgba, (-(-h // th), -(-w // tw), 1))[:h, :w]
    return np.ascontiguousarray(rgba)


def make_texture(pattern: str, colors, nx: int, ny: int, px: int = 32) -> sapien.render.RenderTexture2D:
    """The colour texture of ``texture_pixels``, made once per content while it stays cached.

    The texels, format (``R8G8B8A8Unorm``, sRGB), mip levels, filter and address mode are exactly
    those SAPIEN makes from the same image saved as a PNG file (``tests/test_textures.py``)."""
    key = repr((pattern, colors, max(1, nx), max(1, ny), px))  # as given: the noise seed is drawn from it
    tex = _TEXTURES.get(key)
    if tex is None:
        pixels = texture_pixels(pattern, colors, nx, ny, px)
        tex = sapien.render.RenderTexture2D(pixels, "R8G8B8A8Unorm", srgb=True)
        _TEXTURES.put(key, tex, pixels.nbytes)
    return tex


def _blend_texture(pattern: str, c0, c1, h: int, w: int, px: int, key: str,
                   full: tuple[int, int] | None = None) -> np.ndarray:
    """``noise``: smooth value noise with one feature per period; ``gradient``: a ramp per period (uint8 RGB).

    ``full`` is the (h, w) of the whole texture: noise is resized from a coarse grid sized by it."""
    fh, fw = full or (h, w)
    if pattern == "noise":
        rng = np.random.default_rng(int(key, 16))
        coarse = rng.random((max(2, fh // px + 2), max(2, fw // px + 2))).astype(np.float32)
        a = cv2.resize(coarse, (fw, fh), interpolation=cv2.INTER_CUBIC).clip(0, 1)
    else:
        a = ((np.arange(w) % px) / max(1, px - 1)).astype(np.float32)[None, :].repeat(h, 0)
    return (c0 * (1 - a[..., None]) + c1 * a[..., None]).clip(0, 255).astype(np.uint8)


def _material(color, texture: sapien.render.RenderTexture2D | None = None,
              roughness: float = 0.7) -> sapien.render.RenderMaterial:
    mat = sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=roughness, metallic=0.0)
    if texture is not None:
        mat.base_color_texture = texture
    return mat


@dataclass(frozen=True)
class MeshInfo:
    """Bounds of a mesh after turning it z-up: min and max corners (m, native scale)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@lru_cache(maxsize=None)
def mesh_info(rel_path: str, up_axis: str) -> MeshInfo:
    import trimesh

    mesh = trimesh.load(str(MANISKILL_DIR / rel_path), force="mesh")
    v = np.asarray(mesh.vertices, float)
    if up_axis == "y":
        v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
    return MeshInfo(tuple(v.min(0)), tuple(v.max(0)))


def _mesh_placement(rel_path: str, up_axis: str, extents) -> tuple[sapien.Pose, list[float]]:
    """Local pose + scale that make the mesh z-up, bottom at z=0, centred in xy, sized ``extents``."""
    info = mesh_info(rel_path, up_axis)
    lo, hi = np.array(info.lo), np.array(info.hi)
    scale = np.asarray(extents, float) / np.maximum(hi - lo, 1e-6)
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]) * scale
    q = Y_UP_TO_Z_UP if up_axis == "y" else [1.0, 0.0, 0.0, 0.0]
    if up_axis == "y":  # scale applies in the mesh's native frame: (x, y, z) -> (x, z, y) extents
        native_scale = [scale[0], scale[2], scale[1]]
    else:
        native_scale = list(scale)
    return sapien.Pose(p=(-centre).tolist(), q=q), [float(s) for s in native_scale]


def _yaw_pose(x: float, y: float, z: float, yaw: float) -> sapien.Pose:
    return sapien.Pose(p=[x, y, z], q=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def add_box_collision(builder, half, pose: sapien.Pose | None = None, density: float | None = None) -> None:
    """A box collider of half sizes ``half`` (m) as a convex mesh (``UNIT_BOX`` scaled), not a PhysX box."""
    extra = {} if density is None else {"density": density}
    builder.add_convex_collision_from_file(str(UNIT_BOX), pose=pose or sapien.Pose(),
                                           scale=[float(h) for h in half], **extra)


def non_portable_shapes(scene) -> list[str]:
    """``"<entity>: <shape type>"`` for every collision shape of ``scene`` (a ManiSkill scene) whose
    contact generation depends on the CPU vendor (``NON_PORTABLE_SHAPES``); empty if none."""
    found = []
    for sub in scene.sub_scenes:
        for entity in sub.entities:
            for comp in entity.components:
                for shape in getattr(comp, "collision_shapes", ()):
                    if type(shape).__name__ in NON_PORTABLE_SHAPES:
                        found.append(f"{entity.name}: {type(shape).__name__}")
    return found


def _box(builder, half, p, mat, collide: bool = True, density: float = 500.0) -> None:
    pose = sapien.Pose(p=list(p))
    if collide:
        add_box_collision(builder, half, pose, density)
    builder.add_box_visual(pose=pose, half_size=list(half), material=mat)


def build_floor(scene, layout: HomeLayout):
    x0, y0, x1, y1 = layout.extent
    b = scene.create_actor_builder()
    nx = int(round((x1 - x0) / layout.floor_tile_m))
    ny = int(round((y1 - y0) / layout.floor_tile_m))
    tex = make_texture(layout.floor_pattern, layout.floor_color, min(nx, 96), min(ny, 96))
    half = [(x1 - x0) / 2, (y1 - y0) / 2, 0.05]
    b.add_plane_collision(pose=FLOOR_PLANE)  # the floor's top face, z = 0
    b.add_box_visual(pose=sapien.Pose(p=[0, 0, -0.05]), half_size=half, material=_material((1, 1, 1), tex, 0.8))
    b.initial_pose = sapien.Pose(p=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    return b.build_static(name="floor")


def build_wall(scene, wall: WallSpec, layout: HomeLayout):
    r = wall.rect
    b = scene.create_actor_builder()
    length = 2 * max(r.hx, r.hy)
    n = int(round(length / (wall.tile_m or layout.wall_tile_m)))
    step = 0.06 if wall.contrast is None else wall.contrast
    shade = tuple(min(max(c - step, 0), 1) for c in wall.color)
    tex = make_texture(wall.pattern or layout.wall_pattern, (wall.color, shade), min(n, 64), 1)
    half = [r.hx, r.hy, wall.height / 2]
    add_box_collision(b, half)
    b.add_box_visual(half_size=half, material=_material((1, 1, 1), tex, 0.9))
    b.initial_pose = sapien.Pose(p=[r.cx, r.cy, wall.height / 2])
    return b.build_static(name=wall.name)


def _primitive_furniture(builder, recipe: str, d: float, w: float, h: float, color) -> None:
    """Boxes for a primitive piece; local frame: back at x=-d/2, front at +x, floor z=0."""
    mat = _material(color)
    dark = _material(tuple(c * 0.6 for c in color))
    light = _material(tuple(min(1.0, c * 0.5 + 0.5) for c in color))
    if recipe == "cabinet":
        _box(builder, (d / 2, w / 2, h / 2), (0, 0, h / 2), mat)
        _box(builder, (0.005, 0.004, h * 0.42), (d / 2 + 0.005, 0, h / 2), dark, collide=False)
        for s in (-1, 1):
            _box(builder, (0.01, 0.01, 0.06), (d / 2 + 0.015, s * 0.05, h * 0.6), dark, collide=False)
    elif recipe == "shelf":
        t = 0.02
        for s in (-1, 1):
            _box(builder, (d / 2, t, h / 2), (0, s * (w / 2 - t), h / 2), mat)
        _box(builder, (t / 2, w / 2, h / 2), (-d / 2 + t / 2, 0, h / 2), dark)
        n = max(3, int(h / 0.35))
        for k in range(n + 1):
            z = 0.05 + k * (h - 0.07) / n
            _box(builder, (d / 2, w / 2 - t, t / 2), (0, 0, z), mat)
    elif recipe == "sofa":
        seat_h = 0.45 * h
        _box(builder, (d / 2, w / 2, seat_h / 2), (0, 0, seat_h / 2), mat)
        _box(builder, (0.12, w / 2, h / 2), (-d / 2 + 0.12, 0, h / 2), mat)
        for s in (-1, 1):
            _box(builder, (d / 2, 0.09, 0.33 * h), (0, s * (w / 2 - 0.09), 0.33 * h), dark)
        _box(builder, (d / 2 - 0.15, w / 2 - 0.2, 0.05), (0.08, 0, seat_h + 0.05), light, collide=False)
    elif recipe == "bed":
        base_h = 0.55 * h
        _box(builder, (d / 2, w / 2, base_h / 2), (0, 0, base_h / 2), dark)
        _box(builder, (d / 2 - 0.03, w / 2 - 0.03, (h - base_h) / 2), (0.02, 0, base_h + (h - base_h) / 2), light)
        _box(builder, (0.04, w / 2, (h + 0.45) / 2), (-d / 2 + 0.04, 0, (h + 0.45) / 2), mat)
        _box(builder, (0.2, w / 4, 0.06), (-d / 2 + 0.3, 0, h + 0.06), light, collide=False)
    else:
        raise ValueError(f"unknown primitive furniture recipe '{recipe}'")


def build_furniture(scene, spec: FurnitureSpec, ftype: FurnitureType):
    r = spec.rect
    d, w, h = 2 * r.hx, 2 * r.hy, spec.height
    b = scene.create_actor_builder()
    if ftype.kind == "mesh":
        assert ftype.file is not None
        # extents in the mesh's own (z-up) frame before yaw_offset is applied
        c, s = abs(math.cos(ftype.yaw_offset)), abs(math.sin(ftype.yaw_offset))
        ext = (d, w, h) if c > s else (w, d, h)
        local, scale = _mesh_placement(ftype.file, ftype.up_axis, ext)
        pose = sapien.Pose(q=[math.cos(ftype.yaw_offset / 2), 0, 0, math.sin(ftype.yaw_offset / 2)]) * local
        path = str(MANISKILL_DIR / ftype.file)
        b.add_multiple_convex_collisions_from_file(path, pose=pose, scale=scale)  # one hull per mesh part
        b.add_visual_from_file(path, pose=pose, scale=scale)
    else:
        _primitive_furniture(b, ftype.parts or ftype.id, d, w, h, spec.color)
    b.initial_pose = _yaw_pose(r.cx, r.cy, 0.0, r.yaw)
    return b.build_static(name=spec.name)


def _primitive_object(builder, fam: ObjectFamily, obj: ObjectSpec, mat, density: float) -> None:
    sx, sy, sz = (obj.size * a for a in obj.aspect)
    shape = fam.shape or "box"
    if shape == "box":
        _box(builder, (sx / 2, sy / 2, sz / 2), (0, 0, sz / 2), mat, density=density)
    elif shape in ("cylinder", "mug"):
        rad = sx / 2
        pose = sapien.Pose(p=[0, 0, sz / 2], q=CYL_UPRIGHT)
        builder.add_cylinder_collision(pose=pose, radius=rad, half_length=sz / 2, density=density)
        builder.add_cylinder_visual(pose=pose, radius=rad, half_length=sz / 2, material=mat)
        if shape == "mug":
            hw = 0.25 * rad
            _box(builder, (hw, 0.12 * rad, 0.3 * sz), (rad + hw * 0.8, 0, sz / 2), mat, density=density)
    elif shape == "sphere":
        rad = obj.size / 2
        builder.add_sphere_collision(pose=sapien.Pose(p=[0, 0, rad]), radius=rad, density=density)
        builder.add_sphere_visual(pose=sapien.Pose(p=[0, 0, rad]), radius=rad, material=mat)
    elif shape == "capsule":
        rad = min(sy, sz) / 2
        half = max(sx / 2 - rad, 0.005)
        pose = sapien.Pose(p=[0, 0, rad])
        builder.add_capsule_collision(pose=pose, radius=rad, half_length=half, density=density)
        builder.add_capsule_visual(pose=pose, radius=rad, half_length=half, material=mat)
    elif shape == "dumbbell":
        rad = sy / 2
        bar = sapien.Pose(p=[0, 0, rad])
        builder.add_cylinder_collision(pose=bar, radius=0.3 * rad, half_length=sx / 2, density=density)
        builder.add_cylinder_visual(pose=bar, radius=0.3 * rad, half_length=sx / 2, material=mat)
        for s in (-1, 1):
            end = sapien.Pose(p=[s * (sx / 2 - 0.2 * rad), 0, rad])
            builder.add_sphere_collision(pose=end, radius=rad, density=density)
            builder.add_sphere_visual(pose=end, radius=rad, material=mat)
    else:
        raise ValueError(f"unknown primitive object shape '{shape}'")


def build_object(scene, obj: ObjectSpec, fam: ObjectFamily):
    b = scene.create_actor_builder()
    density = fam.density_kg_m3 * fam.fill
    if fam.kind == "mesh":
        assert fam.file is not None
        info = mesh_info(fam.file, fam.up_axis)
        ext = np.array(info.hi) - np.array(info.lo)
        local, scale = _mesh_placement(fam.file, fam.up_axis, ext * (obj.size / ext.max()))
        path = str(MANISKILL_DIR / fam.file)
        b.add_convex_collision_from_file(path, pose=local, scale=scale, density=density)
        b.add_visual_from_file(path, pose=local, scale=scale)
    else:
        tex = None
        if obj.texture != "plain":
            shade = tuple(c * 0.55 for c in obj.color)
            tex = make_texture(obj.texture, (obj.color, shade), 4, 4, px=16)
        mat = _material((1, 1, 1) if tex else obj.color, tex, 0.5)
        _primitive_object(b, fam, obj, mat, density)
    b.initial_pose = _yaw_pose(obj.x, obj.y, obj.z + 0.002, obj.yaw)
    return b.build(name=obj.name)


def build_lighting(scene, layout: HomeLayout) -> None:
    light = layout.lighting
    scene.set_ambient_light(list(light.ambient))
    scene.add_directional_light(list(light.sun_direction), list(light.sun_color), shadow=False)
    colors = light.room_light_colors or ((1.0, 1.0, 1.0),) * len(light.room_lights)
    for (x, y, z, intensity), color in zip(light.room_lights, colors):
        scene.add_point_light([x, y, z], [intensity * c for c in color], shadow=False)


def build_home(scene, layout: HomeLayout, cat: Catalogue) -> dict[str, object]:
    """Build every actor of ``layout``; returns {"floor", "walls", "furniture", "objects"} handles."""
    floor = build_floor(scene, layout)
    walls = [build_wall(scene, w, layout) for w in layout.walls]
    furniture = [build_furniture(scene, f, cat.furniture_type(f.type_id)) for f in layout.furniture]
    objects = {o.name: build_object(scene, o, cat.object_family(o.family_id)) for o in layout.objects}
    return {"floor": floor, "walls": walls, "furniture": furniture, "objects": objects}
