"""Hypothesis strategies for the numpy core's property tests (tests/unit/test_properties.py).

Profiles, chosen with the environment variable ``HYPOTHESIS_PROFILE`` (default ``ci``):

- ``ci``: the examples ``make test`` runs, sized to keep tests/unit within ~30 s on two cores,
  derandomised: the same examples every run, so what they catch does not come and go
  between runs (a new example set needs a change here or in the strategies);
- ``nightly``: 20× as many, random (``make fuzz``: it explores; a failure prints the blob
  that reproduces it);
- ``dev``: a handful, for editing the tests.

Nothing here needs a conftest: importing this module registers and loads the profile.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

import numpy as np
from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

from addon.shading.illumination import Light, Lighting, Viewer
from addon.shading.materials import Material, Materials
from addon.shading.mesh import MeshArrays
from addon.shading.normals import vertex_normals
from addon.shading.raster import SUBPIXEL
from addon.shading.specular import SPECULAR_IDS
from geometry import mesh_of

# --- profiles -----------------------------------------------------------------------------

CI_EXAMPLES = 100
NIGHTLY_FACTOR = 20

_common = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large], print_blob=True)
settings.register_profile("ci", max_examples=CI_EXAMPLES, derandomize=True, **_common)
# Hypothesis makes derandomize=True the default when it sees a CI environment, and profiles
# inherit the default: the exploring profiles say derandomize=False themselves.
settings.register_profile(
    "nightly", max_examples=CI_EXAMPLES * NIGHTLY_FACTOR, derandomize=False, **_common
)
settings.register_profile("dev", max_examples=10, derandomize=False, **_common)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.load_profile(PROFILE)


# --- numbers and vectors ------------------------------------------------------------------

# Coordinates mix lattice values (which make collinear, coplanar and coincident points,
# hence degenerate faces and exact ties) with arbitrary floats.
lattice = st.integers(-2, 2).map(float)
coordinate = st.one_of(lattice, st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False))
vec3 = st.tuples(coordinate, coordinate, coordinate).map(lambda v: np.array(v, np.float64))
unit_interval = st.floats(0.0, 1.0)
rgb = st.tuples(unit_interval, unit_interval, unit_interval)
SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# Unit vectors: axis-aligned ones (exact dot products of 0 and 1) or any direction.
unit_vectors = st.one_of(
    st.sampled_from([(1, 0, 0), (0, 1, 0), (0, 0, 1), (-1, 0, 0), (0, -1, 0), (0, 0, -1)]).map(
        lambda v: np.array(v, np.float64)
    ),
    vec3.filter(lambda v: np.linalg.norm(v) > 0.1).map(_unit),
)


@st.composite
def rotations(draw) -> np.ndarray:
    """A random proper rotation (3, 3), from a unit quaternion."""
    q = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4)), np.float64)
    if np.linalg.norm(q) < 0.1:
        q = np.array([1.0, 0.0, 0.0, 0.0]) + q
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# --- scenes -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Scene:
    """A mesh, its corner normals' source, a material table and a lighting, all in one world frame.

    ``normal_source`` is ``FACE_AVERAGE`` (``weighting``, with ``fallback`` vertex normals
    or none) or ``MESH`` (``mesh_normals``, one unit normal per corner). ``scale`` is the
    size of the scene, for tolerances. :meth:`moved` applies a rigid motion to all of it.
    """

    positions: np.ndarray  # (V, 3)
    faces: tuple[tuple[int, ...], ...]
    face_material: np.ndarray
    mirrored: bool
    normal_source: str
    weighting: str
    fallback: np.ndarray | None  # (V, 3) unit, or None
    mesh_normals: np.ndarray | None  # (L, 3) unit
    materials: Materials
    lighting: Lighting
    scale: float

    def mesh(self) -> MeshArrays:
        mesh = mesh_of(self.positions, list(self.faces), self.face_material, self.mesh_normals)
        return replace(mesh, mirrored=self.mirrored) if self.mirrored else mesh

    def vertex_normals(self, mesh: MeshArrays) -> np.ndarray | None:
        """What the operators hand a Surface: face-averaged vertex normals (V, 3), or None
        for ``MESH`` (the mesh's own ``corner_normals``)."""
        if self.normal_source == "MESH":
            return None
        normals, _ = vertex_normals(mesh, self.weighting, fallback=self.fallback)
        return normals

    def corner_normals(self, mesh: MeshArrays) -> np.ndarray:
        """The unit normal of every face corner the smooth models interpolate."""
        normals = self.vertex_normals(mesh)
        return mesh.corner_normals if normals is None else np.take(normals, mesh.corner_verts, axis=0)

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """A fan triangulation of every face: corner indices (T, 3) and each one's face."""
        triangles, owner, start = [], [], 0
        for f, face in enumerate(self.faces):
            for k in range(1, len(face) - 1):
                triangles.append((start, start + k, start + k + 1))
                owner.append(f)
            start += len(face)
        return np.array(triangles, np.int64).reshape(-1, 3), np.array(owner, np.int64)

    def moved(self, rotation: np.ndarray, translation: np.ndarray) -> Scene:
        """The same scene after ``x ↦ R·x + t``: mesh, normals, lights (and their axes), viewer."""

        def point(p):
            return np.asarray(p, np.float64) @ rotation.T + translation

        def direction(v):
            return np.asarray(v, np.float64) @ rotation.T

        lights = tuple(
            replace(light, position=tuple(point(light.position)), axis=tuple(direction(light.axis)))
            for light in self.lighting.lights
        )
        viewer = self.lighting.viewer
        if viewer is not None:
            if viewer.position is not None:
                viewer = Viewer(position=tuple(point(viewer.position)))
            else:
                viewer = Viewer(direction=tuple(direction(viewer.direction)))
        return replace(
            self,
            positions=point(self.positions),
            fallback=None if self.fallback is None else direction(self.fallback),
            mesh_normals=None if self.mesh_normals is None else direction(self.mesh_normals),
            lighting=replace(self.lighting, lights=lights, viewer=viewer),
        )


materials = st.builds(
    Material,
    ka=unit_interval,
    kd=unit_interval,
    ks=unit_interval,
    # Below 1 is clamped to 1 by Materials.from_list: that path is exercised too.
    shininess=st.one_of(st.sampled_from([0.0, 1.0, 32.0]), st.floats(0.0, 1000.0)),
    diffuse_color=rgb,
    specular_color=rgb,
    specular_model=st.sampled_from(SPECULAR_IDS),
)


@st.composite
def lights(draw, scale: float, origin: np.ndarray) -> Light:
    kind = draw(st.sampled_from(["POINT", "SUN", "SPOT", "AREA"]))
    intensity = draw(st.one_of(st.just(1.0), st.floats(0.0, 10.0)))
    color = tuple(intensity * np.array(draw(rgb)))
    position = origin + scale * 3.0 * draw(vec3)
    return Light(
        kind,
        color=color,
        position=tuple(position),
        axis=tuple(draw(unit_vectors)),
        spot_size=draw(st.one_of(st.just(math.pi), st.floats(1e-3, math.pi))),
        spot_blend=draw(st.one_of(st.just(0.0), unit_interval)),
    )


@st.composite
def viewers(draw, scale: float, origin: np.ndarray) -> Viewer:
    if draw(st.booleans()):
        return Viewer(position=tuple(origin + scale * 4.0 * draw(vec3)))
    return Viewer(direction=tuple(draw(unit_vectors)))


attenuation_coefficient = st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 10.0))


@st.composite
def scenes(draw, max_vertices: int = 9, max_faces: int = 7) -> Scene:
    """A random mesh (degenerate faces, duplicate vertices, n-gons, non-manifold edges,
    scales from 1e-6 to 1e6, far from the origin or not) with materials, lights and a viewer."""
    count = draw(st.integers(3, max_vertices))
    base = np.array([draw(vec3) for _ in range(count)]).reshape(-1, 3)
    # Duplicate vertices: distinct indices at one position.
    for a, b in draw(st.lists(st.tuples(st.integers(0, count - 1), st.integers(0, count - 1)), max_size=3)):
        base[a] = base[b]
    scale = draw(st.sampled_from(SCALES))
    origin = scale * 10.0 * draw(vec3)
    positions = origin + scale * base
    # Faces: 3 to 6 distinct vertices of few; with few vertices edges are shared by many faces.
    vertex = st.integers(0, count - 1)
    face = st.lists(vertex, min_size=3, max_size=min(6, count), unique=True).map(tuple)
    faces = tuple(draw(st.lists(face, min_size=1, max_size=max_faces)))
    table = draw(st.lists(materials, min_size=1, max_size=3))
    face_material = np.array([draw(st.integers(0, len(table) - 1)) for _ in faces], np.int64)
    corners = sum(len(f) for f in faces)
    normal_source = draw(st.sampled_from(["FACE_AVERAGE", "MESH"]))
    fallback = mesh_normals = None
    if normal_source == "FACE_AVERAGE":
        if draw(st.booleans()):
            fallback = np.array([draw(unit_vectors) for _ in range(count)]).reshape(-1, 3)
    else:
        mesh_normals = np.array([draw(unit_vectors) for _ in range(corners)]).reshape(-1, 3)
    lighting = Lighting(
        lights=tuple(draw(st.lists(lights(scale, origin), max_size=3))),
        ambient=draw(rgb),
        attenuation=draw(st.tuples(*[attenuation_coefficient] * 3)),
        viewer=draw(viewers(scale, origin)),
    )
    return Scene(
        positions=positions,
        faces=faces,
        face_material=face_material,
        mirrored=draw(st.booleans()),
        normal_source=normal_source,
        weighting=draw(st.sampled_from(["UNIFORM", "AREA", "ANGLE"])),
        fallback=fallback,
        mesh_normals=mesh_normals,
        materials=Materials.from_list(table),
        lighting=lighting,
        scale=scale,
    )


# --- samples inside triangles -------------------------------------------------------------

CORNERS = np.eye(3)


@st.composite
def barycentrics(draw) -> np.ndarray:
    """A point of the closed triangle: non-negative weights summing to 1."""
    w = np.array(draw(st.tuples(unit_interval, unit_interval, unit_interval)), np.float64)
    if w.sum() == 0.0:
        w = np.ones(3)
    return w / w.sum()


@st.composite
def uv_triangles(draw) -> tuple[np.ndarray, int, int]:
    """One UV triangle (3, 2) and an image size: the raster samples every mesh triangle gets."""
    uv = draw(
        st.one_of(
            st.just(np.array([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)])),
            st.lists(st.tuples(unit_interval, unit_interval), min_size=3, max_size=3).map(np.array),
        )
    )
    return uv, draw(st.integers(1, 16)), draw(st.integers(1, 16))


# --- triangulations of the unit square, for the rasteriser -------------------------------


def _square():
    points = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    return points, [(0, 1, 2), (0, 2, 3)]


image_sizes = st.tuples(st.integers(1, 48), st.integers(1, 48))


@st.composite
def jittered_grids(draw):
    n = draw(st.integers(1, 6))
    # Below a quarter of a cell in x and y no triangle can flip: each keeps an area of at
    # least (1 − 4·jitter) of its unjittered one.
    jitter = st.floats(-0.24, 0.24)
    points = {}
    for j in range(n + 1):
        for i in range(n + 1):
            x, y = i / n, j / n
            if 0 < i < n:
                x += draw(jitter) / n
            if 0 < j < n:
                y += draw(jitter) / n
            points[i, j] = len(points), (x, y)
    triangles = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = (points[k][0] for k in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)))
            triangles += [(a, b, c), (a, c, d)] if draw(st.booleans()) else [(a, b, d), (b, c, d)]
    return [p for _, p in points.values()], triangles


@st.composite
def fans(draw):
    """A fan from one interior point to points along the square's boundary (corners included)."""
    along = st.lists(st.floats(0.0, 1.0, exclude_min=True, exclude_max=True), max_size=4).map(sorted)
    boundary = []
    for (x0, y0), (x1, y1) in zip(
        [(0, 0), (1, 0), (1, 1), (0, 1)], [(1, 0), (1, 1), (0, 1), (0, 0)], strict=True
    ):
        boundary.append((float(x0), float(y0)))
        boundary += [(x0 + t * (x1 - x0), y0 + t * (y1 - y0)) for t in draw(along)]
    inside = st.floats(0.0, 1.0, exclude_min=True, exclude_max=True)
    centre = (draw(inside), draw(inside))
    points = [centre] + boundary
    k = len(boundary)
    return points, [(0, 1 + m, 1 + (m + 1) % k) for m in range(k)]


@st.composite
def insertions(draw):
    """Two triangles of the square, then points inserted into random triangles (1 → 3 splits)."""
    points, triangles = _square()
    weight = st.floats(0.0, 1.0, exclude_min=True)
    for _ in range(draw(st.integers(0, 12))):
        t = draw(st.integers(0, len(triangles) - 1))
        a, b, c = triangles.pop(t)
        w = np.array([draw(weight), draw(weight), draw(weight)])
        w /= w.sum()
        p = w @ np.array([points[a], points[b], points[c]])
        points.append((float(p[0]), float(p[1])))
        n = len(points) - 1
        triangles += [(a, b, n), (b, c, n), (c, a, n)]
    return points, triangles


def snapped_areas(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Twice the signed area of (T, 3, 2) UV triangles in the rasteriser's fixed point."""
    fx = np.rint(uv[:, :, 0] * width * SUBPIXEL).astype(np.int64)
    fy = np.rint(uv[:, :, 1] * height * SUBPIXEL).astype(np.int64)
    return (fx[:, 1] - fx[:, 0]) * (fy[:, 2] - fy[:, 0]) - (fy[:, 1] - fy[:, 0]) * (fx[:, 2] - fx[:, 0])


@st.composite
def square_tilings(draw) -> tuple[np.ndarray, int, int]:
    """(T, 3, 2) UV triangles that tile the unit square, each in a random corner order, and
    an image size.

    The rasteriser decides coverage on corners snapped to 1/256 texel. A vertex closer than
    that to an edge of its own triangle can snap across it, and then the triangulation
    folds over itself where no float arithmetic would (a limitation of any fixed-point
    rasteriser, kept out of this property: see test_properties.py). So only tilings that
    stay tilings once snapped are drawn: every triangle keeps its (counter-clockwise)
    orientation or becomes degenerate.
    """
    points, triangles = draw(st.one_of(jittered_grids(), fans(), insertions()))
    width, height = draw(image_sizes)
    uv = np.array(points, np.float64)[np.array(triangles)].reshape(-1, 3, 2)
    assume(np.all(snapped_areas(uv, width, height) >= 0))
    orders = [draw(st.permutations(range(3))) for _ in range(len(uv))]
    return np.array([uv[t, order] for t, order in enumerate(orders)]), width, height
