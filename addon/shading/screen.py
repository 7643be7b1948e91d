"""Triangles → pixel samples through a camera (docs/theory.md, "Where each model is evaluated": the preview).

The screen-space sample source beside the UV one: triangles are clipped against the
camera's near plane (and a guard band around the image) in camera space, projected
exactly as Blender projects them (:func:`view_frame`), covered at pixel centres by the
same rasteriser as texels (``raster.UVRaster``, with its top-left rule), given
perspective-correct barycentric weights of the mesh's *original* triangle, and
depth-tested so the nearest surface wins each pixel. The samples are then shaded by the
same ``SurfaceShader`` as texels, so a preview tile and an image bake of one model are
one computation.

Camera space looks down −Z with +Y up (Blender's convention).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import isqrt

import numpy as np

from .mesh import FloatArray, IntArray
from .raster import UVRaster
from .vectors import cm_matvec, column_bounds

Frame = tuple[float, float, float, float]  # left, right, bottom, top

# How far (in image sizes) geometry may reach past the image before it is clipped: keeps
# projected corners within a few image sizes, where the rasteriser's fixed-point edge
# functions are exact, whatever the near plane does to them.
GUARD = 1.0
SAMPLE_COUNTS = (1, 4, 9, 16)


def view_frame(
    *,
    perspective: bool,
    lens: float,
    sensor: tuple[float, float],
    sensor_fit: str,
    ortho_scale: float,
    shift: tuple[float, float],
    resolution: tuple[int, int],
    pixel_aspect: tuple[float, float],
) -> Frame:
    """The image's edges in camera space, as Blender computes them (``BKE_camera_params_compute_viewplane``).

    Perspective: x/(−z) and y/(−z) of the edges (the frame at depth 1); orthographic: x
    and y. The fitted axis spans ``sensor/lens`` (or ``ortho_scale``): AUTO fits the
    wider side of the image as displayed (resolution × pixel aspect) and always measures
    with the sensor *width*; HORIZONTAL fits the width and VERTICAL the height, with the
    sensor width or height. The other axis follows the displayed aspect. Shift moves the
    frame by ``shift × size`` on both axes (so an object at the centre appears at
    ``0.5 − shift`` of the fitted side).
    """
    width = resolution[0] * pixel_aspect[0]
    height = resolution[1] * pixel_aspect[1]
    sensor_size = sensor[1] if sensor_fit == "VERTICAL" else sensor[0]
    horizontal = sensor_fit == "HORIZONTAL" or (sensor_fit == "AUTO" and width >= height)
    size = sensor_size / lens if perspective else ortho_scale
    half_w, half_h = (size / 2, size / 2 * height / width) if horizontal else (size / 2 * width / height, size / 2)
    dx, dy = shift[0] * size, shift[1] * size
    return (dx - half_w, dx + half_w, dy - half_h, dy + half_h)


@dataclass(frozen=True)
class Camera:
    """What projecting needs of a camera.

    ``world_to_camera`` is the inverse of the camera's world matrix with unit axes (as
    Blender views through it, whatever the object's scale). ``frame`` is the image's
    left, right, bottom and top edge in camera space (:func:`view_frame`). Image
    coordinates run 0–1 across the frame; pixel (i, j) has its centre at
    ``((i + ½)/width, (j + ½)/height)``, row j counted from the bottom.
    """

    world_to_camera: FloatArray  # (4, 4)
    perspective: bool
    frame: Frame
    width: int
    height: int
    near: float = 1e-3

    def to_camera(self, points: FloatArray) -> FloatArray:
        """(N, 3) world points → camera space."""
        m = np.asarray(self.world_to_camera, np.float64)
        return cm_matvec(m[:3, :3], np.asarray(points, np.float64).T).T + m[:3, 3]  # no threaded BLAS (vectors.py)

    def project_camera(self, camera: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(N, 3) camera-space points → (N, 2) image coordinates and (N,) depth (> 0 in front)."""
        depth = -camera[:, 2]
        xy = camera[:, :2]
        if self.perspective:
            xy = xy / np.where(depth != 0.0, depth, 1.0)[:, None]
        left, right, bottom, top = self.frame
        uv = (xy - (left, bottom)) / (right - left, top - bottom)
        return uv, depth

    def project(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(N, 3) world points → (N, 2) image coordinates (0–1 across the frame) and (N,) depth."""
        return self.project_camera(self.to_camera(points))

    def window(self, u0: float, v0: float, u1: float, v1: float) -> Camera:
        """The same projection showing only the image rectangle (u0, v0)–(u1, v1), at this size."""
        left, right, bottom, top = self.frame
        w, h = right - left, top - bottom
        return replace(self, frame=(left + u0 * w, left + u1 * w, bottom + v0 * h, bottom + v1 * h))

    def offset(self, dx: float, dy: float) -> Camera:
        """The camera whose pixel centres sample this one at (i + ½ + dx, j + ½ + dy)."""
        du, dv = dx / self.width, dy / self.height
        return self.window(du, dv, 1.0 + du, 1.0 + dv)

    def window_matrix(self, far: float) -> FloatArray:
        """The 4×4 projection to clip space (what ``Object.calc_matrix_camera`` returns)."""
        left, right, bottom, top = self.frame
        n, f = self.near, far
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = 2.0 / (right - left), 2.0 / (top - bottom)
        if self.perspective:
            m[0, 2], m[1, 2] = (right + left) / (right - left), (top + bottom) / (top - bottom)
            m[2, 2], m[2, 3], m[3, 2] = -(f + n) / (f - n), -2.0 * f * n / (f - n), -1.0
        else:
            m[0, 3], m[1, 3] = -(right + left) / (right - left), -(top + bottom) / (top - bottom)
            m[2, 2], m[2, 3], m[3, 3] = -2.0 / (f - n), -(f + n) / (f - n), 1.0
        return m

    def planes(self, guard: float) -> FloatArray:
        """(5, 4) half-spaces ``a·x + b·y + c·z + d >= 0`` in camera space: the near plane,
        then the image's four edges moved out by ``guard`` image sizes."""
        left, right, bottom, top = self.frame
        gx, gy = guard * (right - left), guard * (top - bottom)
        lo_x, hi_x, lo_y, hi_y = left - gx, right + gx, bottom - gy, top + gy
        if self.perspective:  # x/(−z) >= lo  ⟺  x + lo·z >= 0 (in front of the camera)
            sides = [(1, 0, lo_x, 0), (-1, 0, -hi_x, 0), (0, 1, lo_y, 0), (0, -1, -hi_y, 0)]
        else:
            sides = [(1, 0, 0, -lo_x), (-1, 0, 0, hi_x), (0, 1, 0, -lo_y), (0, -1, 0, hi_y)]
        return np.array([(0, 0, -1, -self.near), *sides], np.float64)


# --- clipping -----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ClippedTriangles:
    """Triangles after clipping, in camera space.

    ``corners`` (S, 3, 3); ``source`` (S,) the original triangle of each. The first
    ``whole`` are original triangles unchanged; each later one is a piece of a clipped
    triangle, and ``weights`` (S − whole, 3, 3) gives its corners as barycentric weights
    of the original triangle's corners.
    """

    corners: FloatArray
    source: IntArray
    whole: int
    weights: FloatArray


def clip_triangles(corners: FloatArray, planes: FloatArray) -> ClippedTriangles:
    """Sutherland–Hodgman against each half-space of ``planes`` in turn (a triangle becomes a
    convex polygon of up to 3 + len(planes) corners), then each polygon fanned into triangles.

    Each corner carries its barycentric weights of the original triangle, interpolated
    linearly with its position (exact: clipping happens before any projection). A cut
    point is computed from the edge's inside end towards its outside end, so the two
    triangles sharing an edge get bit-identical cut points and no pixel between them is
    lost or shaded twice.
    """
    corners = np.asarray(corners, np.float64).reshape(-1, 3, 3)
    distance = np.einsum("tkd,pd->tkp", corners, planes[:, :3]) + planes[:, 3]
    inside = distance >= 0.0
    whole = np.flatnonzero(inside.all(axis=(1, 2)))
    outside_one_plane = (~inside).all(axis=1).any(axis=1)
    cut = np.flatnonzero(~inside.all(axis=(1, 2)) & ~outside_one_plane)
    polygons = np.concatenate([corners[cut], np.broadcast_to(np.eye(3), (len(cut), 3, 3))], axis=2)
    counts = np.full(len(cut), 3)
    for plane in planes:
        polygons, counts = _clip_polygons(polygons, counts, plane)
    pieces, source = _fan(polygons, counts, cut)
    return ClippedTriangles(
        np.concatenate([corners[whole], pieces[..., :3]]), np.concatenate([whole, source]), len(whole), pieces[..., 3:]
    )


def _clip_polygons(polygons: FloatArray, counts: IntArray, plane: FloatArray) -> tuple[FloatArray, IntArray]:
    """(T, M, D) polygons (``counts`` corners each; position in the first 3 of D) clipped by one half-space."""
    if not len(polygons):
        return polygons, counts
    slot = np.arange(polygons.shape[1])
    valid = slot < counts[:, None]
    following = np.where(slot + 1 < counts[:, None], slot + 1, 0)
    after = np.take_along_axis(polygons, following[..., None], axis=1)
    d = np.einsum("...i,i->...", polygons[..., :3], plane[:3]) + plane[3]
    d_after = np.take_along_axis(d, following, axis=1)
    inside, inside_after = d >= 0.0, d_after >= 0.0
    crosses = valid & (inside != inside_after)
    # Interpolate from the inside end of the edge towards its outside end.
    start = np.where(inside[..., None], polygons, after)
    end = np.where(inside[..., None], after, polygons)
    d_start, d_end = np.where(inside, d, d_after), np.where(inside, d_after, d)
    t = np.divide(d_start, d_start - d_end, out=np.zeros_like(d), where=crosses)
    cut = start + t[..., None] * (end - start)
    # Each edge k gives its first corner (when inside), then its cut point (when it crosses).
    out = np.stack([polygons, cut], axis=2).reshape(len(polygons), -1, polygons.shape[2])
    keep = np.stack([valid & inside, crosses], axis=2).reshape(len(polygons), -1)
    new_counts = keep.sum(axis=1)
    order = np.argsort(~keep, axis=1, kind="stable")[:, : max(int(new_counts.max()), 3)]
    return np.take_along_axis(out, order[..., None], axis=1), new_counts


def _fan(polygons: FloatArray, counts: IntArray, source: IntArray) -> tuple[FloatArray, IntArray]:
    """Convex polygons → triangles (0, k, k + 1), and each triangle's original triangle."""
    pieces, owners = [], []
    for k in range(1, polygons.shape[1] - 1 if len(polygons) else 0):
        has = np.flatnonzero(counts >= k + 2)
        pieces.append(polygons[has][:, [0, k, k + 1]])
        owners.append(source[has])
    if not pieces:
        return np.zeros((0, 3, polygons.shape[2] if polygons.ndim == 3 else 6)), np.zeros(0, np.int64)
    return np.concatenate(pieces), np.concatenate(owners)


# --- samples ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PixelSamples:
    """The visible surface at each covered pixel: flat pixel index, triangle, weights."""

    pixel: IntArray
    triangle: IntArray
    bary: FloatArray  # perspective-correct: weights of the original triangle's corners' world positions
    depth: FloatArray


def rasterize(camera: Camera, corners: FloatArray) -> PixelSamples:
    """All pixel samples of (T, 3, 3) world-space triangles, before the depth test.

    Triangles crossing the near plane are clipped, not dropped: the samples of their
    pieces carry the original triangle and weights of its corners.
    """
    corners = np.asarray(corners, np.float64).reshape(-1, 3, 3)
    clipped = clip_triangles(camera.to_camera(corners.reshape(-1, 3)).reshape(-1, 3, 3), camera.planes(GUARD))
    screen, depth = camera.project_camera(clipped.corners.reshape(-1, 3))
    screen, depth = screen.reshape(-1, 3, 2), depth.reshape(-1, 3)
    raster = UVRaster(screen, camera.width, camera.height)
    pixels, pieces, weights = [], [], []
    for chunk in raster.chunks():
        pixels.append(chunk.texel)
        pieces.append(chunk.triangle)
        weights.append(np.array(chunk.bary))
    if not pixels:
        return PixelSamples(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
    piece = np.concatenate(pieces)
    screen_bary = np.concatenate(weights)
    corner_depth = depth[piece]
    if camera.perspective:
        # Screen-space weights interpolate 1/depth linearly: b_k/z_k, renormalised.
        over_z = screen_bary / corner_depth
        inverse_depth = over_z.sum(axis=1)
        piece_bary = over_z / inverse_depth[:, None]
        sample_depth = 1.0 / inverse_depth
    else:
        piece_bary = screen_bary
        sample_depth = (screen_bary * corner_depth).sum(axis=1)
    # Coverage is decided on corners snapped to 1/256 pixel and the weights come from the
    # unsnapped ones, so a centre a snap outside its triangle has a weight a little below 0:
    # its depth is the plane's, extrapolated, as GL's would be. Next to a piece clipped at
    # the near plane that can reach in front of it (found by hypothesis: 0.98855·near, a
    # corner 6e-5 from the camera): such a depth is the near plane's.
    np.maximum(sample_depth, camera.near, out=sample_depth)
    bary = piece_bary
    is_piece = np.flatnonzero(piece >= clipped.whole)
    if len(is_piece):  # weights of the piece's corners → weights of the original corners
        bary = piece_bary.copy()
        bary[is_piece] = np.einsum("sk,skm->sm", piece_bary[is_piece], clipped.weights[piece[is_piece] - clipped.whole])
    return PixelSamples(np.concatenate(pixels), clipped.source[piece], bary, sample_depth)


def nearest(samples: list[PixelSamples]) -> tuple[list[np.ndarray], np.ndarray]:
    """The depth test over several objects' samples.

    Returns, per object, the indices of its samples that are the nearest at their pixel,
    and the flat indices of all covered pixels.
    """
    owner = np.concatenate([np.full(len(s.pixel), k) for k, s in enumerate(samples)]) if samples else np.zeros(0, int)
    pixel = np.concatenate([s.pixel for s in samples]) if samples else np.zeros(0, np.int64)
    depth = np.concatenate([s.depth for s in samples]) if samples else np.zeros(0)
    local = np.concatenate([np.arange(len(s.pixel)) for s in samples]) if samples else np.zeros(0, int)
    order = np.lexsort((depth, pixel))
    first = np.ones(len(order), bool)
    first[1:] = pixel[order[1:]] != pixel[order[:-1]]
    winners = order[first]
    return [local[winners[owner[winners] == k]] for k in range(len(samples))], pixel[winners]


# --- antialiasing and framing -------------------------------------------------------------------


def sample_offsets(samples: int) -> FloatArray:
    """(N, 2) sample positions in a pixel, from its centre: a k × k grid rotated by atan(1/k).

    Sample (i, j) sits at ``((k·i + j + ½)/N − ½, (k·j + k − 1 − i + ½)/N − ½)``: the lattice
    spanned by (k, −1)/N and (1, k)/N, a square grid turned by atan(1/k), so every sample
    has its own column and its own row (N-rooks). A near-vertical or near-horizontal edge
    then crosses the samples one at a time and gets N + 1 levels of coverage, where an
    upright k × k grid gives k + 1. N = 4 is the rotated-grid pattern of GPUs' 4× MSAA.
    """
    k = isqrt(samples)
    if samples not in SAMPLE_COUNTS:
        raise ValueError(f"samples per pixel must be one of {SAMPLE_COUNTS}, not {samples}")
    i, j = (a.ravel() for a in np.meshgrid(np.arange(k), np.arange(k), indexing="ij"))
    return np.stack([(k * i + j + 0.5) / samples - 0.5, (k * j + k - 1 - i + 0.5) / samples - 0.5], axis=1)


def visible_bounds(camera: Camera, corner_sets: list[FloatArray]) -> tuple[float, float, float, float] | None:
    """(u0, v0, u1, v1): the image rectangle the triangles' visible parts occupy inside the
    camera's frame (after the near plane), or None when nothing is in view."""
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for corners in corner_sets:
        cam = camera.to_camera(np.asarray(corners, np.float64).reshape(-1, 3)).reshape(-1, 3, 3)
        clipped = clip_triangles(cam, camera.planes(0.0))
        if len(clipped.corners):
            uv, _ = camera.project_camera(clipped.corners.reshape(-1, 3))
            low, high = column_bounds(uv)
            lo, hi = np.minimum(lo, low), np.maximum(hi, high)
    if not np.all(hi >= lo):
        return None
    lo, hi = np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def fit_window(bounds: tuple[float, float, float, float], margin: float = 0.05) -> tuple[float, float, float, float]:
    """The smallest rectangle of the frame's own aspect that holds ``bounds`` with ``margin``
    (a share of its size) on each side, kept inside the frame: the same projection, cropped
    and scaled up evenly on both axes."""
    u0, v0, u1, v1 = bounds
    size = min(max(u1 - u0, v1 - v0, 1e-6) * (1.0 + 2.0 * margin), 1.0)
    cu = min(max((u0 + u1) / 2, size / 2), 1.0 - size / 2)
    cv = min(max((v0 + v1) / 2, size / 2), 1.0 - size / 2)
    return cu - size / 2, cv - size / 2, cu + size / 2, cv + size / 2
