"""Wall set for the DEM kernels: analytic primitives with materials and kinematics.

Each wall is a :mod:`granulab.geometry` primitive packed into one row of
``params (n_w, WALL_PARAM_LEN)`` with its ``type_code``, a material index and a
kinematics row ``kin (n_w, 9)`` = [v (3), omega (3), axis point (3)]: the surface moves
with velocity v + omega x (p - axis point).  Rotation about a wall's own symmetry axis
(a rotor plate, a spinning cylinder) leaves its shape unchanged; translating walls move
their reference point each step (:meth:`WallSet.advance`).  Per-wall tallies (impacts,
impact speed, normal force) are summed from the per-particle tally arrays.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.primitives import BOX, P_POINT, SIDE_INSIDE, WALL_PARAM_LEN, Box


@dataclass
class Wall:
    name: str
    primitive: object
    material: int
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis_point: np.ndarray = field(default_factory=lambda: np.zeros(3))


class WallSet:
    """Host description + device arrays of all analytic walls."""

    def __init__(self, walls: list[Wall]):
        flat: list[Wall] = []
        for w in walls:
            if isinstance(w.primitive, Box) and w.primitive.to_params()[9] == SIDE_INSIDE:
                for k, plane in enumerate(w.primitive.to_planes()):
                    flat.append(Wall(f"{w.name}[{k}]", plane, w.material, w.velocity,
                                     w.omega, w.axis_point))
            else:
                flat.append(w)
        self.walls = flat
        self.names = [w.name for w in flat]
        n = len(flat)
        self.type = np.array([w.primitive.type_code for w in flat], dtype=np.int32).reshape(n)
        self.params = np.array([w.primitive.to_params() for w in flat],
                               dtype=np.float64).reshape(n, WALL_PARAM_LEN)
        self.kin = np.zeros((n, 9))
        for k, w in enumerate(flat):
            self.kin[k, 0:3] = w.velocity
            self.kin[k, 3:6] = w.omega
            self.kin[k, 6:9] = w.axis_point
        self.material = np.array([w.material for w in flat], dtype=np.int32)
        self.translating = [k for k, w in enumerate(flat) if np.any(np.asarray(w.velocity) != 0)]

    def __len__(self) -> int:
        return len(self.walls)

    def advance(self, dt: float) -> bool:
        """Move translating walls by v dt (their reference point, and a box's both
        corners, in the packed rows).  True if any moved."""
        for k in self.translating:
            dv = self.kin[k, 0:3] * dt
            self.params[k, P_POINT:P_POINT + 3] += dv
            if self.type[k] == BOX:
                self.params[k, 3:6] += dv
            self.kin[k, 6:9] += dv
        return bool(self.translating)
