"""The shading models: where the illumination is evaluated, and with which normal.

docs/theory.md, "Where each model is evaluated":

========== ======================================= ===================================
model      evaluated at                            with normal
========== ======================================= ===================================
FLAT       each face's centroid                    the face normal ``N_f``
GOURAUD    each vertex (colours then interpolated) its vertex normal
PHONG      every sample                            interpolated, renormalised
FAST_PHONG every sample                            Bishop & Weimer's Taylor polynomial
========== ======================================= ===================================

A target (a colour attribute, an image, the preview) decides where its samples lie; a
model decides how they are lit. Each model is one entry of :data:`MODELS`: its label,
where it evaluates the equation (:data:`EVALUATED_AT`), how it lights a mesh's vertices
(a colour attribute) and its :class:`Shader` for samples inside triangles (texels,
pixels). At the vertices PHONG and FAST_PHONG have nothing to interpolate, so they are
GOURAUD there (``vertex_colors_as``). A new model is one shader class plus one entry (and
its tests); the UI's enum, default names and preview labels are derived from the registry.

Every model returns what the surface's ``outputs`` ask (``equation.Outputs``: one colour
per group of terms, side by side), from one shading pass.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, Protocol

import numpy as np

from .equation import FULL, Outputs
from .illumination import Lighting, SampleFactors, SurfaceSamples, illuminate
from .materials import Materials
from .mesh import FloatArray, IntArray, MeshArrays
from .normals import FaceNormals, face_normals
from .taylor import FastPhong
from .taylor_error import FAST_PHONG_TOLERANCE, fast_phong_error_bounds
from .texture import SurfaceTextures
from .vectors import gather_columns, normalize, rows

Domain = Literal["POINT", "CORNER"]

# Where a model evaluates the equation (the spec's table, "Shading models"):
EVALUATED_AT = {
    "FACE_CENTROID": "each face's centroid, with the face normal; the face's one colour everywhere on it",
    "VERTEX": "each vertex (or face corner), with its normal; colours interpolated between",
    "SAMPLE": "every sample, with the position and normal interpolated (the normal renormalised)",
    "HELD_AT_CENTROID": "every sample's normal, with L, V and the held light factors at its triangle's centroid",
}


class GivenFactors(Protocol):
    """Factors of the equation computed outside it at the points a model lights (a ray cast:
    shadows' ``V_l``, ambient occlusion's ``A``): called with (N, 3) positions and unit
    normals, returns their :class:`~.lighting.SampleFactors` (or None: none)."""

    def __call__(self, positions: FloatArray, normals: FloatArray) -> SampleFactors | None: ...

# Corner normals closer than this (per component) count as one normal. Blender stores
# custom normals compressed: on a flat-shaded mesh the corners of one vertex read back up
# to 6.4e-5 apart after the same normal was set on all of them (measured, bpy 5.0.1).
SAME_NORMAL = 1e-3
# Corners whose textured Od differ by more than this (per channel, linear) need their own
# value: a vertex on a UV seam, or where the texture changes. Below it, the same colour.
SAME_DIFFUSE = 1e-6


@dataclass(frozen=True, eq=False)
class Surface:
    """One object's surface as every model sees it: geometry, normals, materials, lights.

    ``vertex_normals`` are the face-averaged normals (V, 3), or None to use the mesh's
    own ``corner_normals``. ``triangles`` (T, 3) holds each triangle's face corners and
    ``triangle_face`` (T,) its face: Blender's loop triangles, for samples inside them.
    ``textures``: the material rows whose ``Od`` is a texture, and the corners' UVs; each
    model reads ``Od`` where it lights (FLAT at the face centroid's UV, GOURAUD at each
    corner's, PHONG and FAST_PHONG at each sample's). ``outputs``: the groups of terms every
    model returns. ``given``: the factors computed outside the equation (shadows, ambient
    occlusion), asked for wherever a model lights.
    """

    mesh: MeshArrays
    materials: Materials
    lighting: Lighting
    vertex_normals: FloatArray | None = None
    triangles: IntArray | None = None
    triangle_face: IntArray | None = None
    faces: FaceNormals | None = None  # given when already computed; else computed on use
    textures: SurfaceTextures | None = None
    # FAST_PHONG's largest difference from PHONG: triangles whose bound exceeds it are
    # shaded by exact Phong (taylor_error.py).
    fast_phong_tolerance: float = FAST_PHONG_TOLERANCE
    outputs: Outputs = FULL
    given: GivenFactors | None = None
    # How many samples each triangle will receive, where the target knows it beforehand (an
    # image: its UV area in texels), (T,); None: unknown. FAST_PHONG shades triangles of
    # fewer than FAST_PHONG_MIN_SAMPLES by exact Phong, which costs less there.
    samples_per_triangle: FloatArray | None = None

    @cached_property
    def face_normals(self) -> FaceNormals:
        return self.faces if self.faces is not None else face_normals(self.mesh)

    @cached_property
    def corner_normals(self) -> FloatArray:
        """(L, 3) unit normal of every face corner: the vertex's, or the mesh's own."""
        if self.vertex_normals is None:
            if self.mesh.corner_normals is None:
                raise ValueError("give vertex normals, or a mesh with corner normals")
            return self.mesh.corner_normals
        return rows(self.vertex_normals, self.mesh.corner_verts)

    @cached_property
    def triangle_material(self) -> IntArray:
        return self.mesh.face_material[self.triangle_face]

    def shade(self, samples: SurfaceSamples, material_rows: IntArray, diffuse: FloatArray | None = None) -> np.ndarray:
        """Light samples whose materials are rows of this surface's table (``diffuse``: their
        own ``Od``, where textured); (N, 3·groups) float32."""
        if self.given is not None and samples.factors is None:
            samples = SurfaceSamples(samples.positions, samples.normals, self.given(samples.positions, samples.normals))
        return illuminate(samples, self.materials.at(material_rows, diffuse), self.lighting, self.outputs)

    # ``Od`` where a texture gives it: None when no sample is textured (the table's ``Od``
    # then holds everywhere, and nothing was computed: not even the samples' material rows,
    # 10 ms at 1M corners).

    def corner_diffuse(self) -> FloatArray | None:
        """(L, 3) ``Od`` of every face corner, at the corner's UV."""
        return self._diffuse(lambda: self.mesh.corner_material, lambda uv, picked: uv[picked])

    def face_diffuse(self) -> FloatArray | None:
        """(F, 3) ``Od`` of every face at its centroid's UV: the mean of its corners' UVs
        (the centroid is the mean of its vertices; for a triangle, exactly its UV)."""
        mesh = self.mesh
        return self._diffuse(lambda: mesh.face_material, lambda uv, picked: face_means(mesh, uv)[picked])

    def sample_diffuse(self, triangle: IntArray, bary: FloatArray) -> FloatArray | None:
        """(S, 3) ``Od`` of samples inside triangles, at their barycentrically interpolated UV."""

        def uv_at(uv, picked):
            at = np.asarray(self.triangles, np.int64).reshape(-1, 3)[triangle[picked]]
            weights = bary[picked]
            return sum(weights[:, k, None] * uv[at[:, k]] for k in range(3))

        return self._diffuse(lambda: self.triangle_material[triangle], uv_at)

    def _diffuse(self, rows: Callable[[], IntArray], uv_at) -> FloatArray | None:
        """The textured ``Od`` of samples whose material rows ``rows()`` gives (called only
        when the surface has textures)."""
        if self.textures is None:
            return None
        return self.textures.diffuse(rows(), self.materials.diffuse, uv_at)


def face_means(mesh: MeshArrays, per_corner: FloatArray) -> FloatArray:
    """(F, k) mean over each face's corners of a per-corner (L, k) array."""
    if not mesh.face_count:
        return np.zeros((0, per_corner.shape[1]))
    return np.add.reduceat(per_corner, mesh.face_starts, axis=0) / mesh.face_sizes[:, None]


# --- at the vertices (colour attributes) --------------------------------------------------


@dataclass(frozen=True, eq=False)
class VertexColors:
    """A colour per vertex (``POINT``) or per face corner (``CORNER``)."""

    domain: Domain
    colors: np.ndarray  # (V or L, 3·groups) float32 linear RGB, a colour per group of the surface's outputs


def flat_at_vertices(surface: Surface) -> VertexColors:
    """FLAT: each face lit once at its centroid with its normal; its corners share the colour."""
    mesh = surface.mesh
    return VertexColors("CORNER", mesh.corner_values(face_colors(surface)))


def face_colors(surface: Surface) -> np.ndarray:
    """(F, 3) FLAT colour of every face: lit at the centroid with the face normal."""
    mesh = surface.mesh
    samples = SurfaceSamples(mesh.face_centroids, surface.face_normals.normals)
    return surface.shade(samples, mesh.face_material, surface.face_diffuse())


def gouraud_at_vertices(surface: Surface) -> VertexColors:
    """GOURAUD: a sample at each vertex, or at each corner where a vertex needs several.

    With face-averaged normals every corner of a vertex shares its normal; with the
    mesh's own ``corner_normals`` the corners of one vertex may differ (sharp edges,
    custom normals). Either way, corners whose faces have different materials, or whose
    textured ``Od`` differs (a UV seam, a texture that changes at the vertex), need their
    own value too; then the whole attribute is written on the CORNER domain.
    """
    mesh = surface.mesh
    corner_od = surface.corner_diffuse()
    samples, material_rows, domain = vertex_samples(mesh, surface.vertex_normals, corner_od)
    diffuse = corner_od
    if corner_od is not None and domain == "POINT":
        diffuse = surface.materials.diffuse[material_rows]  # loose vertices: their row's Od
        diffuse[mesh.corner_verts] = corner_od  # the corners of a vertex agree (checked)
    return VertexColors(domain, surface.shade(samples, material_rows, diffuse))


def vertex_samples(
    mesh: MeshArrays, vertex_normals: FloatArray | None = None, corner_diffuse: FloatArray | None = None
) -> tuple[SurfaceSamples, IntArray, Domain]:
    """GOURAUD's samples, their material rows and the domain they fill (see :func:`gouraud_at_vertices`);
    ``corner_diffuse``: each corner's textured ``Od``, when a texture gives it."""
    if vertex_normals is None and mesh.corner_normals is None:
        raise ValueError("give vertex normals, or a mesh with corner normals")
    if _one_value_per_vertex(mesh, vertex_normals is None, corner_diffuse):
        normals = vertex_normals
        if normals is None:
            normals = np.zeros((mesh.vertex_count, 3))
            normals[mesh.corner_verts] = mesh.corner_normals
        # Loose vertices take material row 0, like a face with material index 0.
        material_rows = np.zeros(mesh.vertex_count, np.int64)
        if mesh.face_count and mesh.face_material.max() > 0:
            material_rows[mesh.corner_verts] = mesh.corner_material
        # mesh.points.T: the channel-major positions the normals were computed from, read in place.
        return SurfaceSamples(mesh.points.T, normals), material_rows, "POINT"
    normals = mesh.corner_normals if vertex_normals is None else rows(vertex_normals, mesh.corner_verts)
    return SurfaceSamples(rows(mesh.positions, mesh.corner_verts), normals), mesh.corner_material, "CORNER"


def _one_value_per_vertex(mesh: MeshArrays, compare_normals: bool, corner_diffuse: FloatArray | None = None) -> bool:
    """True when all corners of every vertex share material (and normal, if asked, and
    textured ``Od``, if given)."""
    several_materials = mesh.face_count and mesh.face_material.min() != mesh.face_material.max()
    if not several_materials and not compare_normals and corner_diffuse is None:
        return True
    representative = np.zeros(mesh.vertex_count, np.int64)
    representative[mesh.corner_verts] = np.arange(mesh.corner_count)
    ref = representative[mesh.corner_verts]
    if several_materials and np.any(mesh.corner_material != mesh.corner_material[ref]):
        return False
    if compare_normals:
        normals = mesh.corner_normals
        if np.any(np.abs(normals - rows(normals, ref)) > SAME_NORMAL):
            return False
    if corner_diffuse is not None and np.any(np.abs(corner_diffuse - corner_diffuse[ref]) > SAME_DIFFUSE):
        return False
    return True


# --- inside triangles (texels, pixels) ---------------------------------------------------


class Shader:
    """Shades samples inside a surface's triangles with one model.

    A sample is a triangle of the surface's triangulation and barycentric weights of its
    three corners. Construction does the model's per-surface set-up (lighting faces or
    vertices, Taylor coefficients); each call shades one chunk of samples.
    """

    def __init__(self, surface: Surface):
        self.surface = surface
        # Per corner k of every triangle, channel-major (3, T) arrays, so a sample's value
        # is three contiguous gathers and FMAs.
        self.triangles = np.asarray(surface.triangles, np.int64).reshape(-1, 3)

    def corners(self, per_corner: FloatArray, out: FloatArray | None = None,
                triangles: IntArray | None = None) -> list[FloatArray]:
        """A per-face-corner (L, C) array as three (C, T) arrays, one per triangle corner
        (written into ``out``'s rows 0…3C when given; ``triangles``: these rows of them)."""
        # Made contiguous first: gathering columns of the transposed view is 4x slower (measured).
        values = np.ascontiguousarray(np.asarray(per_corner, np.float64).T)
        return self._gathered(values, self.triangles if triangles is None else triangles, out)

    def corner_points(self, out: FloatArray | None = None, triangles: IntArray | None = None) -> list[FloatArray]:
        """The corner positions of the triangles (``triangles``: these rows of them), three (3, T)."""
        corners = self.triangles if triangles is None else triangles
        return self._gathered(self.surface.mesh.points, self.surface.mesh.corner_verts[corners], out)

    def corner_normals(self, out: FloatArray | None = None, triangles: IntArray | None = None) -> list[FloatArray]:
        """:meth:`corner_points` of the surface's normals. Vertex normals (a smooth surface's,
        whose corner normals are each corner's vertex's) are gathered by vertex, as positions
        are: the bench sphere's Phong set-up took 16 ms through the (L, 3) corner normals, their
        transpose and a gather per triangle corner."""
        surface = self.surface
        corners = self.triangles if triangles is None else triangles
        if surface.vertex_normals is not None:
            channels = np.ascontiguousarray(np.asarray(surface.vertex_normals, np.float64).T)
            return self._gathered(channels, surface.mesh.corner_verts[corners], out)
        return self.corners(surface.corner_normals, out, corners)

    @staticmethod
    def _gathered(values: FloatArray, index: IntArray, out: FloatArray | None) -> list[FloatArray]:
        rows = len(values)
        if out is None:
            return [np.take(values, index[:, k], axis=1) for k in range(3)]
        # mode="clip": numpy buffers a take into ``out`` in its default mode (the indices are the mesh's own)
        return [np.take(values, index[:, k], axis=1, out=out[rows * k:rows * (k + 1)], mode="clip") for k in range(3)]

    def __call__(self, triangle: IntArray, bary: FloatArray) -> np.ndarray:
        """(S, 3·groups) float32 linear RGB of the samples, a colour per group of the surface's outputs."""
        raise NotImplementedError

    @property
    def fallback(self) -> tuple[int, int, int] | None:
        """For models that fall back to exact Phong: (triangles it shades because the model's
        error could exceed its tolerance, triangles, triangles it shades because they are small)."""
        return None

    @staticmethod
    def interpolate(corners: list[FloatArray], triangle: IntArray, bary: FloatArray) -> FloatArray:
        """Σ_k b_k·value_k over the three corners' (C, T) values; (S, C) as a view of (C, S)."""
        total = np.take(corners[0], triangle, axis=1) * bary[:, 0]
        for k in (1, 2):
            total += np.take(corners[k], triangle, axis=1) * bary[:, k]
        return total.T


class FlatShader(Shader):
    """FLAT: the face's colour, lit once at the face centroid with the face normal."""

    def __init__(self, surface: Surface):
        super().__init__(surface)
        self._face_colors = face_colors(surface)
        self._triangle_face = np.asarray(surface.triangle_face, np.int64)

    def __call__(self, triangle, bary):
        return rows(self._face_colors, self._triangle_face[triangle])


class GouraudShader(Shader):
    """GOURAUD: the corners' colours, lit at the vertices, interpolated."""

    def __init__(self, surface: Surface):
        super().__init__(surface)
        mesh = surface.mesh
        corners = SurfaceSamples(rows(mesh.positions, mesh.corner_verts), surface.corner_normals)
        self._colors = self.corners(surface.shade(corners, mesh.corner_material, surface.corner_diffuse()))

    def __call__(self, triangle, bary):
        return self.interpolate(self._colors, triangle, bary).astype(np.float32)


# Samples a Phong pass interpolates at once. 2^15 was the fastest on one thread (2^13–2^17:
# 214, 175, 159, 168, 181 ms); in bakes on both cores (the bench sphere, 3–7 rounds
# interleaved in one process, four runs) 2^15, 2^16 and 2^17 came within 0.85–1.06 of each
# other at 1024² and 4096², in no consistent order: the machine's drift. 2^16 keeps the
# gathered (18, n) table at 9.4 MB, under the 16 MiB blocks the settled heap serves
# (shading.heap), and the estimates' shading temporaries (targets/memory.py) hold it.
PHONG_CHUNK = 1 << 16


class PhongShader(Shader):
    """PHONG: position and normal interpolated, the normal renormalised, lit per sample.

    ``points`` and ``normals``: the triangles' corner positions and normals as
    :meth:`corner_points` and :meth:`corners` give them, when already gathered."""

    def __init__(self, surface: Surface, points: list[FloatArray] | None = None, normals: list[FloatArray] | None = None):
        super().__init__(surface)
        # Per triangle, corner 0 and the edges to corners 1 and 2, of the positions and of the
        # normals, one (18, T) table: a chunk gathers all of it with one take, and
        # ``X = X0 + b1·(X1 − X0) + b2·(X2 − X0)`` is four passes per component, channel-major.
        table = self._table = np.empty((18, len(self.triangles)))
        for part, given, gather in ((table[:9], points, self.corner_points), (table[9:], normals, self.corner_normals)):
            if given is None:
                gather(part)
            else:
                for k, corner in enumerate(given):
                    part[3 * k:3 * k + 3] = corner
            part[3:6] -= part[0:3]
            part[6:9] -= part[0:3]

    def __call__(self, triangle, bary):
        triangle = np.asarray(triangle, np.int64)
        if len(triangle) <= PHONG_CHUNK:
            return self._shade(triangle, bary)
        out = np.empty((len(triangle), self.surface.outputs.width), np.float32)
        for start in range(0, len(triangle), PHONG_CHUNK):
            part = slice(start, start + PHONG_CHUNK)
            out[part] = self._shade(triangle[part], bary[part])
        return out

    def _shade(self, triangle, bary):
        gathered = gather_columns(self._table, triangle)
        b1, b2 = np.ascontiguousarray(bary[:, 1]), np.ascontiguousarray(bary[:, 2])
        for start in (0, 9):  # positions, then normals: (3, S) rows of the gathered table, in place
            base, edge1, edge2 = (gathered[start + 3 * k:start + 3 * k + 3] for k in range(3))
            edge1 *= b1
            edge2 *= b2
            base += edge1
            base += edge2
        points, normals = gathered[0:3], gathered[9:12]
        length = np.sqrt(np.einsum("ij,ij->j", normals, normals))
        normals /= np.where(length > 0.0, length, 1.0)  # a zero normal stays zero
        surface = self.surface
        return surface.shade(
            SurfaceSamples(points.T, normals.T), surface.triangle_material[triangle],
            surface.sample_diffuse(triangle, bary),
        )


# FAST_PHONG's per-triangle set-up (the Taylor coefficients and their error bound) costs
# more than its polynomials save on a triangle of few samples: measured on the bench sphere
# (docs/fast-phong.md), the set-up ~1.2 µs a triangle and the saving ~40–70 ns a sample
# against exact Phong, so below about two dozen samples a triangle exact Phong is the faster
# way to the same colours (fast Phong is within its tolerance of them anyway).
FAST_PHONG_MIN_SAMPLES = 24.0
# The choice is made only where it can matter and is not asked against: on a surface of at
# least this many triangles (fewer cost a few milliseconds of set-up at most, and a small
# scene, a lesson's, shows the method), and with a tolerance below 1 (a whole unit of
# colour: the user asked for Bishop & Weimer's method alone, docs/user-guide.md).
FAST_PHONG_CHOICE_TRIANGLES = 4096
FAST_PHONG_ALONE = 1.0


class FastPhongShader(Shader):
    """FAST_PHONG: Bishop & Weimer's Taylor polynomials per triangle (see taylor.py), and
    exact Phong on the triangles where they could be further from it than the surface's
    ``fast_phong_tolerance`` (the bound of taylor_error.py), and on those the target says
    will hold fewer than :data:`FAST_PHONG_MIN_SAMPLES` samples (``samples_per_triangle``),
    where exact Phong costs less than the polynomials' set-up: no coefficients and no bound
    are computed for those (on surfaces of :data:`FAST_PHONG_CHOICE_TRIANGLES` or more, with
    a tolerance below :data:`FAST_PHONG_ALONE`)."""

    def __init__(self, surface: Surface):
        super().__init__(surface)
        count = len(self.triangles)
        per_triangle = surface.samples_per_triangle
        choose = (per_triangle is not None and count >= FAST_PHONG_CHOICE_TRIANGLES
                  and surface.fast_phong_tolerance < FAST_PHONG_ALONE)
        taylor = np.asarray(per_triangle, np.float64) >= FAST_PHONG_MIN_SAMPLES if choose else None
        if taylor is not None and taylor.all():
            taylor = None
        chosen = np.arange(count) if taylor is None else np.flatnonzero(taylor)
        self.small = count - len(chosen)  # shaded by exact Phong because they are small
        # The chosen triangles' corner normals and positions (all triangles' without a hint).
        corners = self.triangles if taylor is None else self.triangles[chosen]
        normals = self.corner_normals(triangles=corners)
        points = self.corner_points(triangles=corners)
        material = surface.triangle_material if taylor is None else surface.triangle_material[chosen]
        largest = None if surface.textures is None else surface.textures.largest_diffuse(surface.materials.diffuse)
        bound = fast_phong_error_bounds(
            normals, points, material, surface.materials, surface.lighting, largest, surface.outputs
        ) if len(chosen) else np.zeros(0)
        unbounded = ~(bound <= surface.fast_phong_tolerance)  # NaN falls back too
        self.fell_back = int(np.count_nonzero(unbounded))
        self.exact = np.ones(count, bool) if taylor is not None else np.zeros(count, bool)
        self.exact[chosen] = unbounded
        # Each triangle's row among the chosen ones (the polynomials' and the corners above), or
        # None: all triangles are.
        self._local = None
        if taylor is not None:
            self._local = np.zeros(count, np.int64)
            self._local[chosen] = np.arange(len(chosen))
        self._points, self._normals = points, normals
        self._phong = None
        if self.exact.any():
            self._phong = PhongShader(surface, points, normals) if taylor is None else PhongShader(surface)
        # The polynomials are set up for every chosen triangle (those that fall back are rarely
        # many): samples then keep their triangle numbers.
        self._fast_phong = FastPhong(
            tuple(normals), (sum(points) / 3.0).T, material, surface.materials, surface.lighting,
            textured=None if surface.textures is None else surface.textures.textured, outputs=surface.outputs,
        ) if len(chosen) else None

    def _fast(self, triangle, bary):
        surface = self.surface
        local = triangle if self._local is None else self._local[triangle]
        given = None
        if surface.given is not None:  # the factors computed outside the equation, at the samples
            points = self.interpolate(self._points, local, bary)
            given = surface.given(points, normalize(self.interpolate(self._normals, local, bary)))
        return self._fast_phong(local, bary, surface.sample_diffuse(triangle, bary), given)

    def __call__(self, triangle, bary):
        if self._phong is None:
            return self._fast(triangle, bary)
        if self._fast_phong is None:  # every triangle exact (all small, as the bench sphere's at 1024²): no per-sample look
            return self._phong(triangle, bary)
        exact = self.exact[triangle]
        if exact.all():
            return self._phong(triangle, bary)
        if not exact.any():
            return self._fast(triangle, bary)
        out = np.empty((len(triangle), self.surface.outputs.width), np.float32)
        fast = ~exact
        out[fast] = self._fast(triangle[fast], bary[fast])
        out[exact] = self._phong(triangle[exact], bary[exact])
        return out

    @property
    def fallback(self) -> tuple[int, int, int]:
        return self.fell_back, len(self.exact), self.small


def add_fallback(a: tuple[int, ...] | None, b: tuple[int, ...] | None) -> tuple[int, ...] | None:
    """The fallback counts of two shaders together (None: neither falls back)."""
    if a is None or b is None:
        return a or b
    return tuple(x + y for x, y in zip(a, b, strict=True))


def describe_fallback(fell_back: int, triangles: int, small: int, tolerance: float) -> str:
    """The report line of FAST_PHONG's fallback to exact Phong: where the Taylor error could
    exceed the tolerance, and (``small``) where a triangle holds too few samples to pay for
    the polynomials' set-up."""
    share = fell_back / triangles if triangles else 0.0
    line = (
        f"Fast Phong: {fell_back} of {triangles} triangles ({share:.1%}) shaded by exact Phong, where the "
        f"Taylor error could exceed the tolerance {tolerance:.3g} ({tolerance * 255:.3g}/255)"
    )
    if small:
        line += (f"; {small} ({small / triangles:.1%}) hold fewer than {FAST_PHONG_MIN_SAMPLES:.0f} texels, where exact "
                 "Phong is faster than the polynomials' set-up: shaded by exact Phong too")
    return line


# --- the registry -------------------------------------------------------------------------


@dataclass(frozen=True)
class ShadingModel:
    """One shading model: what the UI shows, where it evaluates the equation, and the two
    ways it shades.

    ``smooth``: it shades with vertex (or corner) normals, not only face normals.
    ``evaluated_at``: one of :data:`EVALUATED_AT`. ``vertex_colors_as``: the model it equals
    on a colour attribute, where it has nothing to interpolate between the vertices (the
    bake says so), or None.
    """

    id: str
    label: str
    description: str
    smooth: bool
    evaluated_at: str
    at_vertices: Callable[[Surface], VertexColors]
    shader: type[Shader]
    vertex_colors_as: str | None = None

    def __post_init__(self) -> None:
        if self.evaluated_at not in EVALUATED_AT:
            raise ValueError(f"{self.id}: evaluated at {self.evaluated_at!r}, not one of {', '.join(EVALUATED_AT)}")


_EQUALS_GOURAUD = "(equals Gouraud on vertex colours)"
MODELS: dict[str, ShadingModel] = {
    m.id: m
    for m in (
        ShadingModel("FLAT", "Flat", "One colour per face, lit at its centroid with the face normal",
                     False, "FACE_CENTROID", flat_at_vertices, FlatShader),
        ShadingModel("GOURAUD", "Gouraud", "Lit at the vertices with vertex normals, colours interpolated",
                     True, "VERTEX", gouraud_at_vertices, GouraudShader),
        ShadingModel("PHONG", "Phong", f"Normals interpolated and lit at every sample {_EQUALS_GOURAUD}",
                     True, "SAMPLE", gouraud_at_vertices, PhongShader, vertex_colors_as="GOURAUD"),
        ShadingModel("FAST_PHONG", "Fast Phong", f"Bishop & Weimer's Taylor-series Phong {_EQUALS_GOURAUD}",
                     True, "HELD_AT_CENTROID", gouraud_at_vertices, FastPhongShader, vertex_colors_as="GOURAUD"),
    )
}
MODEL_IDS: tuple[str, ...] = tuple(MODELS)


def model(model_id: str) -> ShadingModel:
    try:
        return MODELS[model_id]
    except KeyError:
        raise ValueError(f"unknown model {model_id!r}") from None
