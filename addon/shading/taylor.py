"""Fast Phong shading: Bishop & Weimer's second-order Taylor polynomials (SIGGRAPH 1986).

docs/theory.md, "Fast Phong (`taylor.py`)". Over a triangle the
interpolated normal is a linear field ``N(x, y) = A·x + B·y + C``; what the illumination
equation needs of it are dot products of the *normalised* normal with a few unit vectors
``W`` (``L``, ``V``, ``H``). Each is expanded to second order about ``x = y = 0``::

    W·N/|N| ≈ T5·x² + T4·xy + T3·y² + T2·x + T1·y + T0

with ``a=W·A, b=W·B, c=W·C, d=A·A, e=A·B, f=A·C, g=B·B, h=B·C, i=C·C`` and ::

    T0 = c/√i
    T1 = (b·i − c·h)/(i√i)                 T2 = (a·i − c·f)/(i√i)
    T3 = (3c·h² − c·g·i − 2b·h·i)/(2i²√i)  T4 = (3c·f·h − c·e·i − b·f·i − a·h·i)/(i²√i)
    T5 = (3c·f² − c·d·i − 2a·f·i)/(2i²√i)

Per triangle, ``L``, ``V`` (hence ``H``) and the light factors fast Phong holds (``f_att``
and the spot factor ``S``: ``lighting.LIGHT_FACTORS``) are held at the triangle's
centroid, so per sample only the polynomials are left to evaluate: no
position, no renormalised normal, no per-sample light or view vector, which is what makes
the method cheaper than exact Phong (``PHONG`` in models.py).

The triangle's coordinates are ``x = b1 − 1/3``, ``y = b2 − 1/3`` for barycentric weights
``(b0, b1, b2)``: the expansion is about the centroid, which measures 3 to 5
times more accurate than expanding about a vertex. Then ``A = N1 − N0``, ``B = N2 − N0``,
``C = (N0 + N1 + N2)/3``.

:class:`FastPhong` does the per-triangle work once; each call then shades a chunk of
samples, evaluating the quadratics in Horner form from the coefficients of each sample's
triangle. The method's forward differences (``I += D; D += 2·T5`` along a row) are not used:
they need evenly spaced samples along runs, which a (triangle, barycentric) sample list
does not promise, and in numpy a running sum costs a pass per difference order plus the
resets at run boundaries, no fewer passes than Horner's five multiplies and five adds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import equation
from .equation import FULL, Accumulator, Coefficients, Outputs, TermInputs, needs_viewer
from .lighting import At, Lighting, SampleFactors, light_factor, light_vectors
from .materials import Materials
from .materials import rows_in_use as used_rows
from .mesh import FloatArray, IntArray
from .vectors import cm_add, cm_dot, cm_unit, gather_columns

# Samples are shaded in chunks so that the float64 temporaries (about 25 rows of CHUNK
# numbers with two lights) stay a few tens of MB.
CHUNK = 1 << 17

# Triangles per chunk of the per-triangle set-up: its temporaries (a few dozen rows of this
# many numbers) stay in cache and come from the allocator's free lists, not fresh pages.
SETUP_CHUNK = 1 << 13

# ``i = |C|²`` at or below this fraction of ``|A|² + |B|² + |C|²`` counts as a zero normal
# at the expansion point: the coefficients grow like ``(|A|/|C|)²`` and would mean nothing
# (or overflow). The test is relative because the expansion does not depend on the scale
# of N (a constant field of tiny normals is still exact). Such triangles get ambient only,
# as a zero normal does in illuminate().
ZERO_NORMAL = 1e-12

_THIRD = 1.0 / 3.0


@dataclass(frozen=True, eq=False)
class NormalField:
    """The geometry half of the coefficients: everything that does not depend on ``W``.

    Channel-major ``A, B, C`` (3, T). The formulas of docs/theory.md are used with their powers of
    ``i`` distributed over the terms, ``T5 = ½·(3ĉ·f̂² − ĉ·d̂ − 2â·f̂)`` with ``ĉ = c/√i``,
    ``â = a/√i``, ``f̂ = f/i``, ``d̂ = d/i`` and so on: the same numbers, but ``i²√i``
    itself would underflow (|C| < 1e-62) long before the ratios mean nothing. The products
    that do not depend on ``W`` are formed once per triangle here and reused for every light.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    inv_len: FloatArray  # 1/√i, 0 where the normal at the expansion point is zero
    f_: FloatArray  # f/i
    h_: FloatArray  # h/i
    p3: FloatArray  # (3h² − g·i)/(2i²) = 1.5·ĥ² − 0.5·ĝ, the factor of ĉ in T3
    p4: FloatArray  # (3f·h − e·i)/i² = 3f̂ĥ − ê, the factor of ĉ in T4
    p5: FloatArray  # (3f² − d·i)/(2i²) = 1.5·f̂² − 0.5·d̂, the factor of ĉ in T5

    @classmethod
    def from_vectors(cls, A: FloatArray, B: FloatArray, C: FloatArray) -> NormalField:
        # W·N/|N| does not change when N is scaled, so each field is scaled to components of
        # at most 1 first: then d..i neither overflow nor underflow, whatever the input's size.
        largest = np.maximum(np.maximum(np.abs(A).max(0), np.abs(B).max(0)), np.abs(C).max(0))
        scale = 1.0 / np.where(largest > 0.0, largest, 1.0)
        A, B, C = A * scale, B * scale, C * scale
        d, e, f = (np.einsum("ij,ij->j", A, v) for v in (A, B, C))
        g, h, i = np.einsum("ij,ij->j", B, B), np.einsum("ij,ij->j", B, C), np.einsum("ij,ij->j", C, C)
        valid = (i > ZERO_NORMAL * (d + g + i)) & (i > 0.0)
        inv_i = np.where(valid, 1.0 / np.where(valid, i, 1.0), 0.0)
        f_, h_ = f * inv_i, h * inv_i
        return cls(
            A=A,
            B=B,
            C=C,
            inv_len=np.sqrt(inv_i),
            f_=f_,
            h_=h_,
            p3=1.5 * h_ * h_ - 0.5 * g * inv_i,
            p4=3.0 * f_ * h_ - e * inv_i,
            p5=1.5 * f_ * f_ - 0.5 * d * inv_i,
        )

    def coefficients(self, w: FloatArray) -> FloatArray:
        """(6, T) coefficients for unit ``w``: (3,) shared or (3, T) per triangle."""
        a_, b_, c_ = (cm_dot(v, w) * self.inv_len for v in (self.A, self.B, self.C))
        out = np.empty((6, len(self.inv_len)))
        out[0] = c_  # c/√i
        out[1] = b_ - c_ * self.h_  # (b·i − c·h)/(i√i)
        out[2] = a_ - c_ * self.f_  # (a·i − c·f)/(i√i)
        out[3] = c_ * self.p3 - b_ * self.h_  # (3c·h² − c·g·i − 2b·h·i)/(2i²√i)
        out[4] = c_ * self.p4 - b_ * self.f_ - a_ * self.h_  # (3c·f·h − c·e·i − b·f·i − a·h·i)/(i²√i)
        out[5] = c_ * self.p5 - a_ * self.f_  # (3c·f² − c·d·i − 2a·f·i)/(2i²√i)
        return out


def evaluate(coefficients: FloatArray, x: FloatArray, y: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """The polynomial ``T0 + x·(T2 + T5·x + T4·y) + y·(T1 + T3·y)`` per sample (Horner form).

    ``coefficients`` is (6, S) (or (6,) shared), ``x`` and ``y`` are (S,). Five multiplies
    and five adds, written in place: each numpy pass over a chunk costs about as much as
    its arithmetic, so the count of passes is what matters.
    """
    t0, t1, t2, t3, t4, t5 = coefficients
    out = np.multiply(t5, x, out=out)
    out += t2
    tmp = t4 * y
    out += tmp
    out *= x
    np.multiply(t3, y, out=tmp)
    tmp += t1
    tmp *= y
    out += tmp
    out += t0
    return out


class _Table:
    """Per-triangle numbers that every sample needs, stacked as rows of one (K, T) array,
    so that each chunk gathers all of them with one ``take`` (or ``repeat``)."""

    def __init__(self, triangle_count: int):
        self.count = triangle_count
        self.rows: list[np.ndarray] = []
        self.size = 0

    def add(self, values: FloatArray) -> int | slice:
        """Store (T,) or (k, T) values; their row (an int) or rows (a slice) in the table."""
        values = np.asarray(values, np.float64)
        ref: int | slice = self.size if values.ndim == 1 else slice(self.size, self.size + len(values))
        values = values.reshape(-1, self.count)
        self.rows.append(values)
        self.size += len(values)
        return ref

    def stack(self, out: FloatArray | None = None) -> FloatArray:
        """The rows as one (K, T) array, written into ``out`` when given (a block of columns
        of the whole surface's table: no second copy to join the chunks)."""
        if out is None:
            return np.concatenate(self.rows) if self.rows else np.empty((0, self.count))
        if self.rows:
            np.concatenate(self.rows, out=out)
        return out


_Ref = int | slice | float  # a row or rows of the gathered table, or a constant


def _pick(gathered: FloatArray, ref: _Ref) -> FloatArray | float:
    """Row(s) ``ref`` of a chunk's gathered table, or the constant ``ref`` itself."""
    return ref if isinstance(ref, float) else gathered[ref]


@dataclass(frozen=True, eq=False)
class _LightTerms:
    """One light's references into the table: ``N̂·L`` coefficients, ``f_att·S``, and the
    specular inputs the models in use ask for (``L·V``; ``N̂·H`` coefficients)."""

    n_dot_l: slice  # six rows T0..T5
    factor: int | None  # the held factors' product f_att·S; None for a sun (1)
    l_dot_v: int | float | None  # a constant under a sun with an orthographic viewer
    n_dot_h: slice | None


class _TaylorDots:
    """The dot products of one light at a chunk's samples, from the polynomials (see
    ``specular.Dots``): what a specular model reads, evaluated only when it asks."""

    def __init__(self, plan: _Plan, g: FloatArray, x: FloatArray, y: FloatArray, terms: _LightTerms, n_l, shared: dict):
        self._plan, self._g, self._x, self._y, self._terms, self._shared = plan, g, x, y, terms, shared
        self.n_l = n_l

    def n_v(self) -> FloatArray:
        if "n_v" not in self._shared:  # the same for every light
            self._shared["n_v"] = evaluate(self._g[self._plan.n_dot_v], self._x, self._y)
        return self._shared["n_v"]

    def l_v(self) -> FloatArray | float:
        return _pick(self._g, self._terms.l_dot_v)

    def n_h(self) -> FloatArray:
        return evaluate(self._g[self._terms.n_dot_h], self._x, self._y)


class FastPhong:
    """FAST_PHONG for one set of triangles and one lighting, applied to chunks of samples.

    Construction does the per-triangle half of Bishop & Weimer's method: ``L``, ``V``,
    ``H``, ``f_att`` and ``S`` at each centroid and the polynomials' coefficients (about
    0.2 µs a triangle with two lights, measured); a call does the per-sample half.

    The equation is illuminate()'s, ``ka·Od·Ia·A + Σ F_l·Il·(kd·Od·max(N̂·L, 0) + ks·Os·spec)``,
    summed by the same accumulator (``equation.py``), with ``N̂·L``, ``N̂·V`` and ``N̂·H`` the
    polynomials (docs/theory.md, "Fast Phong"), ``N̂·L`` clamped to [0, 1]. Each specular
    model of ``specular.py`` reads the polynomials it asks for (PHONG's ``R·V`` is
    ``2(N̂·L)(N̂·V) − L·V``, BLINN's ``N̂·H``) and its lobe makes ``spec`` of it. ``F_l`` is
    the held factors' product at the centroid times the factors given per sample (a
    call's ``factors``: shadows' ``V_l``), and ``A`` is given per sample too.
    ``outputs``: the groups of terms a call returns, side by side (``equation.Outputs``).
    As in illuminate(), a viewer is needed only when a sample lies on a triangle whose
    material has ``ks > 0``: without one, such samples raise ValueError.

    ``textured`` (one bool per material row): rows whose ``Od`` varies per sample (a
    texture). Then a call may give each sample's ``Od`` (``diffuse``), which multiplies
    its ambient and diffuse terms; the per-triangle ``ka·Od·Ia`` and ``kd·Od`` are not
    used for such calls. Without it (or for calls without ``diffuse``) the untextured
    path runs exactly as before: only textured surfaces pay for the extra rows.
    """

    def __init__(
        self,
        triangle_normals: FloatArray,
        triangle_centroids: FloatArray,
        triangle_material: IntArray,
        materials: Materials,
        lighting: Lighting,
        textured: np.ndarray | None = None,
        outputs: Outputs = FULL,
    ):
        corners = _corner_columns(triangle_normals)
        self.count = corners[0].shape[1]
        centroids = np.asarray(triangle_centroids, np.float64).reshape(-1, 3)
        self.material = np.asarray(triangle_material, np.int64).ravel()
        if not (len(centroids) == len(self.material) == self.count):
            raise ValueError("triangle normals, centroids and materials must have one row per triangle")
        rows_in_use = used_rows(self.material, len(materials))
        self.outputs = outputs
        # Without a viewer the specular term cannot be formed; that is an error only for
        # samples that land on a shiny triangle (checked per call), not for the others.
        blind = lighting.viewer is None and needs_viewer(outputs, materials, rows_in_use, lighting)
        self._shiny = (materials.ks > 0.0) if blind else None
        per_sample_od = textured is not None and bool(np.any(np.asarray(textured, bool)[rows_in_use]))
        plan = None
        if self.count:
            # In chunks of triangles, each writing its columns of one table: every chunk has
            # the same layout (it depends on the materials in use, the lights and the viewer
            # only), so the first chunk's tells the table's height.
            def chunk_plan(start: int, out: FloatArray | None = None) -> _Plan:
                part = slice(start, start + SETUP_CHUNK)
                return _Plan([c[:, part] for c in corners], centroids[part], self.material[part], rows_in_use,
                             materials, lighting, outputs, not blind, per_sample_od, out)

            plan = chunk_plan(0)
            if self.count > SETUP_CHUNK:
                table = np.empty((len(plan.table), self.count))
                table[:, :SETUP_CHUNK] = plan.table
                for start in range(SETUP_CHUNK, self.count, SETUP_CHUNK):
                    chunk_plan(start, table[:, start:start + SETUP_CHUNK])
                plan.table = table
        self._plan = plan

    def __call__(self, sample_triangle: IntArray, sample_bary: FloatArray, diffuse: FloatArray | None = None,
                 factors: SampleFactors | None = None) -> np.ndarray:
        """(S, 3·groups) float32 linear RGB of samples given by triangle and barycentric weights
        (``diffuse``: each sample's own ``Od``, (S, 3); needs ``textured`` at construction;
        ``factors``: those given per sample, shadows' ``V_l`` and ambient occlusion's ``A``)."""
        sample_triangle = np.asarray(sample_triangle, np.int64).ravel()
        bary = np.asarray(sample_bary, np.float64).reshape(-1, 3)
        if len(bary) != len(sample_triangle):
            raise ValueError("sample triangles and barycentric weights must have one row per sample")
        if diffuse is not None:
            diffuse = np.asarray(diffuse, np.float64).reshape(-1, 3)
            if len(diffuse) != len(sample_triangle):
                raise ValueError("per-sample diffuse colours must have one row per sample")
            if self._plan is not None and not self._plan.per_sample_od:
                raise ValueError("per-sample Od needs the textured rows at construction")
        out = np.empty((len(sample_triangle), self.outputs.width), np.float32)
        if not len(out):
            return out
        if sample_triangle.min() < 0 or sample_triangle.max() >= self.count:
            raise ValueError("a sample names a triangle that does not exist")
        if self._shiny is not None and np.any(self._shiny[self.material[sample_triangle]]):
            raise ValueError("a material has a specular term (ks > 0) but there is no viewer")
        plan = self._plan
        for start in range(0, len(out), CHUNK):
            stop = start + CHUNK
            gathered = gather_columns(plan.table, sample_triangle[start:stop])
            x = bary[start:stop, 1] - _THIRD
            y = bary[start:stop, 2] - _THIRD
            od = None if diffuse is None else np.ascontiguousarray(diffuse[start:stop].T)
            color = plan.shade(gathered, x, y, od, None if factors is None else factors[start:stop])
            for channel in range(len(color)):  # one strided row at a time: 8x faster than out[...] = color.T (measured)
                out[start:stop, channel] = color[channel]
        return out


def _corner_columns(triangle_normals) -> list[FloatArray]:
    """Corner normals as three channel-major (3, T) arrays, from (T, 3, 3) (triangle, corner,
    channel) or from three (3, T) arrays already."""
    if isinstance(triangle_normals, (tuple, list)):
        return [np.asarray(c, np.float64).reshape(3, -1) for c in triangle_normals]
    normals = np.asarray(triangle_normals, np.float64).reshape(-1, 3, 3)
    return [np.ascontiguousarray(normals[:, k, :].T) for k in range(3)]


class _Plan:
    """The per-triangle half of the method: coefficients, and how a chunk uses them.

    ``rows_in_use``: the material rows that samples may name (decides which terms exist,
    and whether materials are constants or per-triangle rows); ``specular=False`` leaves
    the terms that read ``V`` out (no viewer: samples that would need them are refused
    earlier); ``out``: where to write the chunk's table (its columns of the surface's).

    Per chunk of samples, :meth:`shade` hands the accumulator (``equation.py``) each term's
    weight (constants, or the gathered rows) and, per light, ``x`` of each term summed over
    the lights (``Term.value`` of the polynomials), times ``F_l``.
    """

    def __init__(
        self,
        corners: list[FloatArray],
        centroids: FloatArray,
        material: IntArray,
        rows_in_use: IntArray,
        mats: Materials,
        lighting: Lighting,
        outputs: Outputs = FULL,
        specular: bool = True,
        per_sample_od: bool = False,
        out: FloatArray | None = None,
    ):
        n0, n1, n2 = corners
        count = n0.shape[1]
        geometry = NormalField.from_vectors(n1 - n0, n2 - n0, (n0 + n1 + n2) * _THIRD)
        p = np.ascontiguousarray(centroids.T)
        table = _Table(count)
        self.outputs = outputs
        self.lighting, self.lights = lighting, lighting.lights
        self.colors = np.stack([np.asarray(light.color, np.float64) for light in lighting.lights], axis=1) \
            if lighting.lights else np.zeros((3, 0))  # (3, lights)

        # Materials: one in use means constants (as in illuminate); several, per-triangle rows.
        self.single = len(rows_in_use) == 1
        m = rows_in_use[:1] if self.single else material
        od = mats.diffuse[m].T  # (3, 1) or (3, T)
        coefficients = Coefficients(mats.ka[m], mats.kd[m], mats.ks[m], od, mats.specular[m].T)
        terms = [t for t in equation.TERMS if t.id in outputs]
        weights = {t.id: t.weight(coefficients) for t in terms}
        # The terms summed over the lights that are there: a weight on a row in use (Od white: a
        # texture may give any), and V when they read it. The same for every chunk of the set-up.
        used = Coefficients(mats.ka[rows_in_use], mats.kd[rows_in_use], mats.ks[rows_in_use],
                            np.ones((3, len(rows_in_use))), mats.specular[rows_in_use].T)
        self.lit = [t for t in terms if t.per_light and lighting.lights and np.any(t.weight(used))
                    and (specular or not t.needs_viewer)]
        self.specular_on = any(t.needs_viewer for t in self.lit)
        # The specular models in use, and which dot products the terms read (specular.py).
        models_in_use = np.unique(mats.specular_model[rows_in_use]) if self.specular_on else np.zeros(0, np.int64)
        model_column: int | float = float(models_in_use[0]) if len(models_in_use) == 1 else 0.0
        shininess = mats.shininess[m]
        if self.single:
            shininess = float(shininess[0])
        else:
            shininess = table.add(shininess)
            if len(models_in_use) > 1:
                model_column = table.add(mats.specular_model[material].astype(np.float64))
        self.inputs = TermInputs(shininess, model_column, models_in_use)  # table references, picked per chunk
        needed = frozenset().union(*(t.uses(self.inputs) for t in self.lit))
        # Each term's weight: constants with one material, else rows of the table. The terms not
        # summed over the lights take their light in (the ambient term's Ia). With per-sample Od
        # (textures) the weights are formed per chunk from the coefficients and each sample's Od.
        self.per_sample_od = per_sample_od
        self.unlit = [t for t in terms if not t.per_light]
        self.weights: dict[str, object] = {}
        self.coefficients: dict[str, object] = {}
        for t in terms:  # samples a call gives no Od of their own use these
            weight = weights[t.id] if t.per_light else weights[t.id] * t.light(lighting)
            self.weights[t.id] = weight if self.single else table.add(weight)
        if per_sample_od:
            for name in ("ka", "kd", "ks"):
                column = getattr(coefficients, name)
                self.coefficients[name] = float(column[0]) if self.single else table.add(column)
            self.coefficients["os"] = coefficients.os if self.single else table.add(coefficients.os)

        v = lighting.viewer.vectors(p) if self.specular_on else None  # (3,) orthographic or (3, T)
        self.n_dot_v = table.add(geometry.coefficients(v)) if "n_v" in needed else None
        self.terms = []
        for j, light in enumerate(lighting.lights):
            l, distance = light_vectors(p, light)  # at the centroids (Bishop & Weimer), like f_att and S
            held = light_factor(At(light, j, lighting, l, distance), held=True)
            factor = None if held is None else table.add(held)
            l_dot_v = n_dot_h = None
            if "l_v" in needed:
                l_dot_v = cm_dot(l, v)
                l_dot_v = float(l_dot_v) if np.ndim(l_dot_v) == 0 else table.add(l_dot_v)
            if "n_h" in needed:
                n_dot_h = table.add(geometry.coefficients(cm_unit(cm_add(l, v))[0]))
            self.terms.append(_LightTerms(table.add(geometry.coefficients(l)), factor, l_dot_v, n_dot_h))
        self.table = table.stack(out)

    def shade(self, g: FloatArray, x: FloatArray, y: FloatArray, od: FloatArray | None = None,
              given: SampleFactors | None = None) -> FloatArray:
        """(3·groups, n) colours of one chunk from its gathered table rows ``g`` and coordinates
        (``od``: each sample's own ``Od``, (3, n), when textured; ``given``: the factors
        given per sample)."""
        total = Accumulator(self.outputs, len(x), self._weights(g, od))
        if self.terms and self.lit:
            lights = len(self.terms)
            total.lights(self._factors(g, x, y, given), {t.id: slice(k * lights, (k + 1) * lights)
                                                         for k, t in enumerate(self.lit)}, self.colors)
        for t in self.unlit:
            light = None if od is None else t.light(self.lighting)  # folded into the weight when not textured
            total.unlit(t.id, light, None if given is None else t.given(given))
        return total.result()

    def _weights(self, g: FloatArray, od: FloatArray | None) -> dict[str, FloatArray]:
        """Each term's material weight for a chunk: (3, 1) constants with one material in use,
        else the gathered rows; with ``od`` (textures) formed from the coefficients and it."""
        if od is not None:
            c = {name: ref if self.single else g[ref] for name, ref in self.coefficients.items()}
            coefficients = Coefficients(c["ka"], c["kd"], c["ks"], od, c["os"])
            return {t.id: t.weight(coefficients) for t in equation.TERMS if t.id in self.outputs}
        if self.single:
            return {term_id: np.asarray(w).reshape(3, -1) for term_id, w in self.weights.items()}
        return {term_id: g[ref] for term_id, ref in self.weights.items()}

    def _factors(self, g: FloatArray, x: FloatArray, y: FloatArray, given: SampleFactors | None = None) -> FloatArray:
        """Per light, ``x`` of each term summed over the lights at each sample, ``F_l`` folded
        in: rows ``k·lights + j`` for term ``k`` of ``self.lit`` and light ``j`` (the clamped
        ``N̂·L``, then ``spec`` by each sample's model and its lobe)."""
        n = len(x)
        lights = len(self.terms)
        # The colours are spread over the channels afterwards, once, by one matrix product.
        factors = np.empty((len(self.lit) * lights, n))
        inputs = TermInputs(_pick(g, self.inputs.shininess), _pick(g, self.inputs.model), self.inputs.models)
        shared: dict = {}
        for j, terms in enumerate(self.terms):
            n_dot_l = evaluate(g[terms.n_dot_l], x, y)
            dots = _TaylorDots(self, g, x, y, terms, n_dot_l, shared)
            values = [t.value(dots, inputs, factors[k * lights + j]) for k, t in enumerate(self.lit)]
            factor = None if terms.factor is None else g[terms.factor]
            if given is not None:
                per_sample = light_factor(At(self.lights[j], j, self.lighting, given=given), held=False)
                if per_sample is not None:
                    factor = per_sample if factor is None else factor * per_sample
            if factor is not None:
                for value in values:
                    value *= factor
        return factors
