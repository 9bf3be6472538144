"""The topology and reference configuration of a run (``ModelInfo``), SI units.

Not I/O: the run files store it under ``/model`` (:mod:`dfem.io`), the scene
builders make it (:mod:`dfem.settle`, :mod:`dfem.impact`) and the engine is
built from it (:mod:`dfem.simulation`). Element ids are triangles first, then
quads (element ``t + k`` is quad ``k``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROLE_GRAIN = 0
ROLE_PROJECTILE = 1


def checked_array(value, dtype, shape, name):
    """``value`` as a C-contiguous array of ``dtype``, checked against ``shape`` (None = any)."""
    a = np.ascontiguousarray(value, dtype=dtype)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class ModelInfo:
    """Topology and reference configuration of a run (``/model``), SI units.

    nodes0 : (n, 2) float64, m, reference node coordinates.
    triangles : (t, 3) int64, node indices (counter-clockwise); element ids 0..t.
    quads : (q, 4) int64, node indices; element ids t..t+q.
    triangle_body : (t,) int64, quad_body : (q,) int64, body of each element.
    body_material : (b,) int64, material of each body.
    body_role : (b,) int8, 0 grain, 1 projectile.
    materials : (m, 3) float64, rows (density kg/m^3, Young's modulus Pa, Poisson's ratio).
    obstacle_names : list of str, (o,).
    obstacle_vertices : (o, 4, 2) float64, m, polygon obstacles at t = 0 (NaN-padded; all NaN for half-planes).
    obstacle_normal : (o, 2) float64, half-plane normal, towards the free side (NaN for polygons).
    obstacle_point : (o, 2) float64, m, half-plane point / polygon position at t = 0.
    thickness : m. bin_width, bin_depth : m (bin x in [0, bin_width], floor at y = 0).
    projectile_body : int, the projectile's body (-1: none). projectile_radius : m (NaN: none).
    """

    nodes0: np.ndarray
    triangles: np.ndarray
    quads: np.ndarray
    triangle_body: np.ndarray
    quad_body: np.ndarray
    body_material: np.ndarray
    body_role: np.ndarray
    materials: np.ndarray
    obstacle_names: list
    obstacle_vertices: np.ndarray
    obstacle_normal: np.ndarray
    obstacle_point: np.ndarray
    thickness: float
    bin_width: float
    bin_depth: float
    projectile_body: int = -1
    projectile_radius: float = float("nan")

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        put("nodes0", checked_array(self.nodes0, np.float64, (None, 2), "nodes0"))
        put("triangles", checked_array(np.reshape(self.triangles, (-1, 3)), np.int64, (None, 3), "triangles"))
        put("quads", checked_array(np.reshape(self.quads, (-1, 4)), np.int64, (None, 4), "quads"))
        t, q = len(self.triangles), len(self.quads)
        put("triangle_body", checked_array(np.reshape(self.triangle_body, (-1,)), np.int64, (t,), "triangle_body"))
        put("quad_body", checked_array(np.reshape(self.quad_body, (-1,)), np.int64, (q,), "quad_body"))
        put("body_material", checked_array(self.body_material, np.int64, (None,), "body_material"))
        b = len(self.body_material)
        put("body_role", checked_array(self.body_role, np.int8, (b,), "body_role"))
        put("materials", checked_array(np.reshape(self.materials, (-1, 3)), np.float64, (None, 3), "materials"))
        names = [str(s) for s in self.obstacle_names]
        put("obstacle_names", names)
        o = len(names)
        put("obstacle_vertices", checked_array(np.reshape(self.obstacle_vertices, (-1, 4, 2)), np.float64, (o, 4, 2),
                                        "obstacle_vertices"))
        put("obstacle_normal", checked_array(np.reshape(self.obstacle_normal, (-1, 2)), np.float64, (o, 2), "obstacle_normal"))
        put("obstacle_point", checked_array(np.reshape(self.obstacle_point, (-1, 2)), np.float64, (o, 2), "obstacle_point"))
        for name in ("thickness", "bin_width", "bin_depth", "projectile_radius"):
            put(name, float(getattr(self, name)))
        put("projectile_body", int(self.projectile_body))
        n = len(self.nodes0)
        for name in ("triangles", "quads"):
            a = getattr(self, name)
            if a.size and (a.min() < 0 or a.max() >= n):
                raise ValueError(f"{name}: node indices must be in [0, {n}), got [{a.min()}, {a.max()}]")
        for name in ("triangle_body", "quad_body"):
            a = getattr(self, name)
            if a.size and (a.min() < 0 or a.max() >= b):
                raise ValueError(f"{name}: body indices must be in [0, {b}), got [{a.min()}, {a.max()}]")
        m = len(self.materials)
        if b and (self.body_material.min() < 0 or self.body_material.max() >= m):
            raise ValueError(f"body_material: material indices must be in [0, {m})")
        if not np.isin(self.body_role, (ROLE_GRAIN, ROLE_PROJECTILE)).all():
            raise ValueError("body_role: every role must be 0 (grain) or 1 (projectile)")
        if not -1 <= self.projectile_body < b:
            raise ValueError(f"projectile_body = {self.projectile_body}: must be -1 (none) or a body in [0, {b})")

    def __repr__(self):
        return (f"ModelInfo({self.n_nodes} nodes, {len(self.triangles)} triangles, {len(self.quads)} quads, "
                f"{self.n_bodies} bodies, {self.n_grains} grains, projectile_body={self.projectile_body}, "
                f"obstacles={self.obstacle_names})")

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.nodes0)

    @property
    def n_elements(self) -> int:
        """Number of elements, triangles plus quads."""
        return len(self.triangles) + len(self.quads)

    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
        return len(self.body_material)

    @property
    def element_body(self) -> np.ndarray:
        """Body of every element, (e,) int64, triangles then quads."""
        return np.concatenate([self.triangle_body, self.quad_body])

    @property
    def element_material(self) -> np.ndarray:
        """Material of every element, (e,) int64."""
        return self.body_material[self.element_body]

    @property
    def element_role(self) -> np.ndarray:
        """Role of every element's body, (e,) int8: 0 grain, 1 projectile."""
        return self.body_role[self.element_body]

    @property
    def grain_elements(self) -> np.ndarray:
        """Indices of the triangles whose body is a grain, (n_grains,) int64 (grain i is row i of the analysis)."""
        return np.flatnonzero(self.body_role[self.triangle_body] == ROLE_GRAIN)

    @property
    def n_grains(self) -> int:
        """Number of grain triangles."""
        return len(self.grain_elements)

    @property
    def projectile_elements(self) -> np.ndarray:
        """Element ids (triangles then quads) of the projectile body, (k,) int64; empty if none."""
        if self.projectile_body < 0:
            return np.zeros(0, dtype=np.int64)
        return np.flatnonzero(self.element_body == self.projectile_body)

    @property
    def projectile_nodes(self) -> np.ndarray:
        """Node indices of the projectile, ascending, (k,) int64; empty if none."""
        e = self.projectile_elements
        t = len(self.triangles)
        nodes = [self.triangles[e[e < t]].ravel(), self.quads[e[e >= t] - t].ravel()]
        return np.unique(np.concatenate(nodes)).astype(np.int64)


__all__ = ["ModelInfo", "ROLE_GRAIN", "ROLE_PROJECTILE", "checked_array"]
