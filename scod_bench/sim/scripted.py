"""Hand-built homes for tests, examples and maps: exact geometry, no randomness.

``scripted_home`` is one 6 m x 4 m room; optional extras are a short wall beside
the arm of a robot standing at ``ROBOT_BASE`` facing +x, and a box in its sweep.
"""

from __future__ import annotations

import math

from .layout import HomeLayout, Lighting, ObjectSpec, Rect, SceneConfig, WallSpec

ROOM = (0.0, 0.0, 6.0, 4.0)
ROBOT_BASE = (2.0, 2.0, 0.0)  # x, y (m), yaw (rad): arm points along +x when the pan is 0
WALL_COLOR = (0.85, 0.82, 0.75)


def _room_walls(t: float = 0.12, h: float = 2.5) -> list[WallSpec]:
    x0, y0, x1, y1 = ROOM
    return [
        WallSpec("wall-south", Rect((x0 + x1) / 2, y0 - t / 2, 0.0, (x1 - x0) / 2 + t, t / 2), h, WALL_COLOR, True),
        WallSpec("wall-north", Rect((x0 + x1) / 2, y1 + t / 2, 0.0, (x1 - x0) / 2 + t, t / 2), h, WALL_COLOR, True),
        WallSpec("wall-west", Rect(x0 - t / 2, (y0 + y1) / 2, 0.0, t / 2, (y1 - y0) / 2), h, WALL_COLOR, True),
        WallSpec("wall-east", Rect(x1 + t / 2, (y0 + y1) / 2, 0.0, t / 2, (y1 - y0) / 2), h, WALL_COLOR, True),
    ]


def scripted_home(wall_beside_arm: bool = False, box_in_sweep: bool = False, name: str = "scripted") -> HomeLayout:
    """The scripted room. The side wall runs along x at y = 2.15..2.21 for x in [2.45, 3.25]
    (left of the arm, about 0.2 rad of pan away); the box (15 cm) stands 0.3 rad left of the arm."""
    walls = _room_walls()
    if wall_beside_arm:
        walls.append(WallSpec("wall-beside-arm", Rect(2.85, 2.18, 0.0, 0.40, 0.03), 1.2, (0.7, 0.3, 0.3), False))
    objects = []
    if box_in_sweep:
        sx, sy = ROBOT_BASE[0] + 0.03, ROBOT_BASE[1]
        r, a = 0.60, 0.30
        objects.append(ObjectSpec("object-0", "box", 0.15, (1.0, 1.0, 1.0), (0.2, 0.35, 0.9), "plain",
                                  sx + r * math.cos(a), sy + r * math.sin(a), 0.0, 0.0, "floor"))
    extra = ("wall" if wall_beside_arm else "") + ("box" if box_in_sweep else "")
    return HomeLayout(
        config=SceneConfig(f"{name}{'-' + extra if extra else ''}", 0), palette="oak-cream", rooms=(ROOM,),
        walls=tuple(walls), furniture=(), objects=tuple(objects),
        lighting=Lighting((0.35, 0.35, 0.35), (-0.3, -0.4, -0.85), (0.9, 0.9, 0.9), ((3.0, 2.0, 2.3, 4.0),)),
        floor_color=((0.55, 0.38, 0.22), (0.47, 0.31, 0.17)), floor_pattern="planks", floor_tile_m=0.25,
        wall_pattern="plain", wall_tile_m=1.0, extent=(-0.12, -0.12, 6.12, 4.12),
    )
