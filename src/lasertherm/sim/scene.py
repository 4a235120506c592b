"""Scene content: materials, the room with its furniture, persons, the V target, the circle-grid board.

All geometry is in the world frame (REP-103, z up, origin at a room corner on the floor), metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim.raycast import (
    Box,
    CircleBoard,
    EllipticCylinder,
    Primitive,
    RoomInterior,
    Sphere,
    Triangles,
)

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Material:
    """Surface properties: temperature (°C, thermal), laser reflectivity (0..1, 905 nm), NoIR albedo."""

    name: str
    temperature_c: float
    reflectivity: float
    albedo: float


@dataclass
class Materials:
    """The material table; primitives refer to materials by index."""

    items: list[Material] = field(default_factory=list)

    def add(self, m: Material) -> int:
        for i, old in enumerate(self.items):
            if old == m:
                return i
        self.items.append(m)
        return len(self.items) - 1

    def table(self, attr: str) -> Array:
        """(n_materials,) values of one attribute."""
        return np.array([float(getattr(m, attr)) for m in self.items], dtype=np.float64)


ROOM_SIZE = (12.0, 8.0, 3.0)


@dataclass
class Scene:
    """Static primitives (the room) plus the material table. Dynamic objects are passed per frame."""

    materials: Materials
    static: list[Primitive]
    room_lo: Array
    room_hi: Array


def build_room(
    materials: Materials,
    *,
    room_temp_c: float = 20.0,
    furniture: bool = True,
    radiator: bool = False,
    radiator_temp_c: float = 55.0,
) -> Scene:
    """The room: 12 m × 8 m × 3 m, walls/floor at ``room_temp_c``; furniture (a cabinet behind-right of the
    rig, a table and a shelf at the left wall, a chair at the right) kept out of the space in front of the
    rig where targets and persons are put; an optional radiator (1.0 m × 1.0 m, ``radiator_temp_c``) at the
    far wall, 7° left of the rig's axis (inside the thermal camera's view, crossed by the scan plane)."""
    wall = materials.add(Material("wall", room_temp_c, 0.75, 0.18))
    floor = materials.add(Material("floor", room_temp_c - 1.0, 0.4, 0.10))
    ceiling = materials.add(Material("ceiling", room_temp_c + 1.0, 0.7, 0.15))
    wood = materials.add(Material("furniture", room_temp_c, 0.55, 0.25))
    metal = materials.add(Material("cabinet", room_temp_c - 0.5, 0.85, 0.30))
    lo = np.zeros(3)
    hi = np.array(ROOM_SIZE)
    prims: list[Primitive] = [RoomInterior(lo, hi, floor=floor, ceiling=ceiling, wall=wall)]
    if furniture:
        prims += [
            Box(np.array([0.9, 0.2, 0.0]), np.array([1.6, 0.8, 1.8]), metal),  # cabinet, behind right
            Box(np.array([3.5, 7.0, 0.0]), np.array([5.0, 7.8, 1.1]), wood),  # table at the left wall
            Box(np.array([8.0, 7.5, 0.0]), np.array([9.5, 7.95, 2.0]), wood),  # shelf at the left wall
            Box(np.array([6.0, 0.3, 0.0]), np.array([6.5, 0.8, 0.9]), wood),  # chair at the right wall
        ]
    if radiator:
        hot = materials.add(Material("radiator", radiator_temp_c, 0.8, 0.3))
        prims.append(Box(np.array([11.82, 4.8, 0.15]), np.array([11.92, 5.8, 1.15]), hot))
    return Scene(materials, prims, lo, hi)


def target_primitive(
    target: Target, T_world_target: RigidTransform, materials: Materials, temperature_c: float | None = None
) -> Triangles:
    """The heated V target's plates (wood, ``target.temperature_c`` unless given) posed in the world."""
    temp = target.temperature_c if temperature_c is None else temperature_c
    # plates alternate slightly in NoIR albedo (wood grain, angle to the light): distinguishable in the NoIR
    plates = [
        materials.add(Material(f"target plate {k % 2}", float(temp), 0.6, 0.55 if k % 2 == 0 else 0.42))
        for k in range(target.n_plates)
    ]
    # any convex plate as triangles (fan), each with its plate's material
    verts = T_world_target.apply(target.triangles.reshape(-1, 3)).reshape(-1, 3, 3)
    return Triangles(verts, np.array(plates, dtype=np.int64)[target.triangle_plate])


@dataclass(frozen=True)
class BoardSpec:
    """The heated circle-grid board: ``cols × rows`` circles at ``spacing`` (OpenCV pattern size
    ``(cols, rows)``), circle ``radius``, board ``margin`` around the outer circle centres; thermal: circles
    at ``circle_temp_c`` on a board at ``board_temp_c``; NoIR: albedos."""

    cols: int = 9
    rows: int = 6
    spacing: float = 0.0375
    radius: float = 0.011
    margin: float = 0.04
    circle_temp_c: float = 42.0
    board_temp_c: float = 27.0
    circle_albedo: float = 0.08
    board_albedo: float = 0.85

    def object_points(self) -> Array:
        """(cols·rows, 3) circle centres in the board frame, row by row (x fastest): OpenCV's order for
        ``findCirclesGrid`` with pattern size ``(cols, rows)``."""
        j, i = np.mgrid[0 : self.rows, 0 : self.cols]
        return np.stack(
            [i.ravel() * self.spacing, j.ravel() * self.spacing, np.zeros(i.size)], axis=1
        ).astype(np.float64)

    def center(self) -> Array:
        return np.array([(self.cols - 1) * self.spacing / 2, (self.rows - 1) * self.spacing / 2, 0.0])


def board_primitive(spec: BoardSpec, T_world_board: RigidTransform, materials: Materials) -> CircleBoard:
    board = materials.add(Material("board", spec.board_temp_c, 0.7, spec.board_albedo))
    circ = materials.add(Material("board circle", spec.circle_temp_c, 0.7, spec.circle_albedo))
    return CircleBoard(
        np.asarray(T_world_board.R),
        np.asarray(T_world_board.t),
        spec.rows,
        spec.cols,
        spec.spacing,
        spec.radius,
        spec.margin,
        board,
        circ,
    )


@dataclass(frozen=True)
class PersonSpec:
    """A standing person: torso (vertical elliptic cylinder, clothing), head (sphere, skin), two legs
    (cylinders, trousers). Dimensions in metres."""

    torso_a: float = 0.19  # half shoulder-to-shoulder width (along the person's y)
    torso_b: float = 0.12  # half depth (chest to back)
    torso_z: tuple[float, float] = (0.85, 1.50)
    head_radius: float = 0.10
    head_z: float = 1.64
    leg_radius: float = 0.075
    leg_offset: float = 0.10
    clothing_c: float = 31.0
    skin_c: float = 34.0
    trousers_c: float = 29.5


def person_primitives(
    x: float, y: float, heading: float, materials: Materials, spec: PersonSpec | None = None
) -> list[EllipticCylinder | Sphere]:
    """A person standing at world ``(x, y)`` facing ``heading`` (radians about z): torso, head, legs."""
    s = spec or PersonSpec()
    cloth = materials.add(Material("clothing", s.clothing_c, 0.5, 0.3))
    skin = materials.add(Material("skin", s.skin_c, 0.45, 0.35))
    trousers = materials.add(Material("trousers", s.trousers_c, 0.4, 0.2))
    # semi-axis a along the shoulders: the shoulder line is perpendicular to the heading
    torso = EllipticCylinder(x, y, s.torso_a, s.torso_b, heading + np.pi / 2, *s.torso_z, cloth)
    head = Sphere(np.array([x, y, s.head_z]), s.head_radius, skin)
    side = np.array([-np.sin(heading), np.cos(heading)]) * s.leg_offset
    legs = [
        EllipticCylinder(
            x + k * side[0], y + k * side[1], s.leg_radius, s.leg_radius, 0.0, 0.0, s.torso_z[0], trousers
        )
        for k in (1.0, -1.0)
    ]
    return [torso, head, *legs]
