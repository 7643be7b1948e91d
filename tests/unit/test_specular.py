"""The specular models' registry (addon/shading/specular.py) against hand-written formulas.

Every entry of SPECULAR_MODELS is tested by looping over the registry: a new entry fails
here until its formula is written out in HAND_WRITTEN, and then it is checked through
illuminate() and through fast Phong like the others.
"""

import math

import numpy as np
import pytest

import addon.shading.illumination as illumination
from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials, SampleMaterials
from addon.shading.specular import SPECULAR_IDS, SPECULAR_MODELS, specular_index
from addon.shading.taylor import FastPhong
from registry_checks import check_lobe

rng = np.random.default_rng(1975)


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def phong(n, l, v):
    """``R·V`` with the mirror direction ``R = 2(N·L)N − L`` formed explicitly."""
    r = 2.0 * np.sum(n * l, axis=1, keepdims=True) * n - l
    return np.sum(r * v, axis=1)


def blinn(n, l, v):
    """``N·H`` with the half-way vector ``H = (L + V)/|L + V|``."""
    return np.sum(n * unit(l + v), axis=1)


# The highlight's cosine of each registered model, written out from its definition.
HAND_WRITTEN = {"PHONG": phong, "BLINN": blinn}


def hand_specular(model_id, n, l, v, shininess):
    """``spec = max(cosine, 0)^n``, and 0 where ``N·L ≤ 0``."""
    assert model_id in HAND_WRITTEN, f"specular model {model_id} has no hand-written formula in this test"
    cosine = HAND_WRITTEN[model_id](n, l, v)
    spec = np.maximum(cosine, 0.0) ** shininess
    return np.where(np.sum(n * l, axis=1) > 0.0, spec, 0.0)


def test_every_registered_model_has_a_hand_written_formula_and_its_own_index():
    assert set(HAND_WRITTEN) == set(SPECULAR_IDS)
    assert SPECULAR_IDS == tuple(m.id for m in SPECULAR_MODELS)
    for index, model in enumerate(SPECULAR_MODELS):
        assert specular_index(model.id) == index
        table = Materials.from_list([Material(specular_model=model.id)])
        assert table.specular_model.tolist() == [index]
    with pytest.raises(ValueError, match="specular model"):
        specular_index("COOK_TORRANCE")
    with pytest.raises(ValueError, match="specular model"):
        Materials.from_list([Material(specular_model="COOK_TORRANCE")])


def configurations(count):
    """Random normals, light and view directions: V scattered about the mirror direction of
    L by a random amount (from 0.3° to far off), so the highlight, its flanks and its
    absence are all sampled; a quarter of the lights below the surface."""
    n = unit(rng.normal(size=(count, 3)))
    l = unit(rng.normal(size=(count, 3)))
    l = np.where((np.sum(n * l, axis=1) < 0.0)[:, None], -l, l)  # above the surface ...
    l[: count // 4] = -l[: count // 4]  # ... but for a quarter
    r = 2.0 * np.sum(n * l, axis=1, keepdims=True) * n - l
    spread = np.exp(rng.uniform(np.log(0.005), np.log(2.0), count))[:, None]
    v = unit(r + spread * rng.normal(size=(count, 3)))
    return n, l, v


@pytest.mark.parametrize("model_id", SPECULAR_IDS)
@pytest.mark.parametrize("light_kind", ["SUN", "POINT"])
def test_illuminate_gives_the_hand_written_specular_term(model_id, light_kind):
    # Specular only (ka = kd = 0) with ks·Os = (0.5, 0.25, 1): every channel is a multiple of
    # spec. A sun and an orthographic viewer, or a point light (f_att = 1: c = 1, 0, 0) and
    # a perspective viewer at random distances along L and V.
    count = 60
    points = rng.normal(size=(count, 3))
    specular_color = np.array([0.5, 0.25, 1.0])
    for shininess in (1.0, 7.0, 32.0, 200.0):
        n, l, v = configurations(count)
        material = Material(
            ka=0.0, kd=0.0, ks=1.0, shininess=shininess, specular_color=tuple(specular_color), specular_model=model_id
        )
        table = Materials.from_list([material])
        got = np.empty((count, 3))
        for k in range(count):
            if light_kind == "SUN":
                light, viewer = Light("SUN", axis=tuple(l[k])), Viewer(direction=tuple(v[k]))
            else:
                light = Light("POINT", position=tuple(points[k] + rng.uniform(0.5, 5.0) * l[k]))
                viewer = Viewer(position=tuple(points[k] + rng.uniform(0.5, 5.0) * v[k]))
            lighting = Lighting(lights=(light,), viewer=viewer, attenuation=(1.0, 0.0, 0.0))
            got[k] = illuminate(SurfaceSamples(points[k : k + 1], n[k : k + 1]), table.at([0]), lighting)[0]
        expected = hand_specular(model_id, n, l, v, shininess)
        np.testing.assert_allclose(
            got, expected[:, None] * specular_color, rtol=1e-6, atol=1e-7, err_msg=f"n = {shininess}"
        )
        # The configurations reach the highlight, its flanks and the unlit side.
        assert np.any(expected > 0.5) and np.any((expected > 1e-3) & (expected < 0.5)) and np.any(expected == 0)


def test_the_models_differ_where_the_hand_formulas_do():
    # N = +Z, L at 60° from N, V at 20° on the other side: R (at −60°) is 40° from V, so
    # R·V = cos 40°; H bisects L and V at 20° from N, so N·H = cos 20°. The models differ
    # here, so comparing each with its own formula tells them apart.
    n = np.array([[0.0, 0.0, 1.0]])
    l = np.array([[math.sin(math.radians(60)), 0.0, math.cos(math.radians(60))]])
    v = np.array([[-math.sin(math.radians(20)), 0.0, math.cos(math.radians(20))]])
    np.testing.assert_allclose(phong(n, l, v), math.cos(math.radians(40)), rtol=1e-12)
    np.testing.assert_allclose(blinn(n, l, v), math.cos(math.radians(20)), rtol=1e-12)
    values = {}
    for model_id in SPECULAR_IDS:
        table = Materials.from_list([Material(ka=0.0, kd=0.0, ks=1.0, shininess=10.0, specular_model=model_id)])
        lighting = Lighting(lights=(Light("SUN", axis=tuple(l[0])),), viewer=Viewer(direction=tuple(v[0])))
        values[model_id] = illuminate(SurfaceSamples(np.zeros((1, 3)), n), table.at([0]), lighting)[0, 0]
        assert values[model_id] == pytest.approx(hand_specular(model_id, n, l, v, 10.0)[0], rel=1e-6)
    assert len(set(np.round(list(values.values()), 6))) == len(values)


@pytest.mark.parametrize("model_id", SPECULAR_IDS)
def test_fast_phong_at_the_centroid_with_equal_normals_is_illuminate(model_id):
    # With equal corner normals the normal field is constant and the polynomials exact;
    # L, V, f_att and S are held at the centroid, where the sample is.
    count = 200
    normals = unit(rng.normal(size=(count, 3)))
    positions = rng.normal(size=(count, 1, 3)) + 0.3 * rng.normal(size=(count, 3, 3))
    centroids = positions.mean(axis=1)
    lights = (
        Light("SUN", axis=tuple(unit([0.3, -0.4, 0.8]))),
        Light("POINT", color=(1.0, 0.8, 0.6), position=(2.0, 1.0, 3.0)),
        Light("SPOT", color=(0.5, 0.5, 1.0), position=(0.0, 0.0, 4.0), axis=(0, 0, 1), spot_size=1.5, spot_blend=0.4),
    )
    table = Materials.from_list(
        [
            Material(specular_model=model_id),
            Material(ka=0.1, kd=0.6, ks=0.9, shininess=7, diffuse_color=(1, 0.2, 0.1), specular_model=model_id),
        ]
    )
    lighting = Lighting(lights=lights, viewer=Viewer(position=(1.0, -5.0, 2.0)), attenuation=(0.5, 0.3, 0.1))
    material = rng.integers(0, 2, count)
    triangle_normals = np.repeat(normals[:, None], 3, axis=1)
    fast = FastPhong(triangle_normals, centroids, material, table, lighting)(
        np.arange(count), np.full((count, 3), 1 / 3)
    )
    exact = illuminate(SurfaceSamples(centroids, normals), table.at(material), lighting)
    np.testing.assert_allclose(fast, exact, atol=1e-6)
    assert np.any(exact.sum(axis=1) > 1.0)  # highlights included


# --- a table that mixes specular models --------------------------------------------------


def mixed_scene(count=600):
    points = rng.normal(size=(count, 3))
    normals = unit(rng.normal(size=(count, 3)))
    lighting = Lighting(
        lights=(Light("SUN", axis=tuple(unit([0.2, 0.5, 0.8]))), Light("POINT", position=(1.0, -1.0, 3.0))),
        viewer=Viewer(position=(0.5, -4.0, 2.0)),
        attenuation=(1.0, 0.1, 0.02),
    )
    # The same coefficients but for the specular model: only the model tells the rows apart.
    materials = [Material(ks=0.9, shininess=12.0, specular_model=model_id) for model_id in ("PHONG", "BLINN")]
    return points, normals, lighting, materials


@pytest.mark.parametrize("chunk", [None, 7])
def test_a_mixed_table_lights_each_sample_as_its_row_alone(chunk, monkeypatch):
    points, normals, lighting, materials = mixed_scene()
    rows = rng.integers(0, 2, len(points))
    if chunk is not None:  # chunks of one row as well as mixed ones
        monkeypatch.setattr(illumination, "CHUNK", chunk)
        rows[:14] = 0
        rows[14:21] = 1
    samples = SurfaceSamples(points, normals)
    mixed = illuminate(samples, Materials.from_list(materials).at(rows), lighting)
    for row, material in enumerate(materials):
        mine = rows == row
        alone = illuminate(
            SurfaceSamples(points[mine], normals[mine]),
            Materials.from_list([material]).at(np.zeros(mine.sum(), int)),
            lighting,
        )
        np.testing.assert_array_equal(mixed[mine], alone, err_msg=material.specular_model)
    # A wrong row would show: the two models' colours differ.
    swapped = illuminate(samples, Materials.from_list(materials).at(1 - rows), lighting)
    assert np.abs(swapped - mixed).max() > 0.1


def test_a_mixed_table_in_fast_phong_shades_each_triangle_as_its_row_alone():
    count = 150
    normals = unit(rng.normal(size=(count, 1, 3)) + 0.15 * rng.normal(size=(count, 3, 3)))
    positions = rng.normal(size=(count, 1, 3)) + 0.3 * rng.normal(size=(count, 3, 3))
    _, _, lighting, materials = mixed_scene()
    material = rng.integers(0, 2, count)
    tri = np.repeat(np.arange(count), 20)
    bary = rng.dirichlet([1, 1, 1], len(tri))
    centroids = positions.mean(axis=1)
    mixed = FastPhong(normals, centroids, material, Materials.from_list(materials), lighting)(tri, bary)
    for row, m in enumerate(materials):
        alone = FastPhong(normals, centroids, np.zeros(count, int), Materials.from_list([m]), lighting)(tri, bary)
        mine = material[tri] == row
        np.testing.assert_allclose(mixed[mine], alone[mine], atol=1e-6, err_msg=m.specular_model)


def test_sample_materials_slice_with_their_table():
    table = Materials.from_list([Material(), Material(specular_model="BLINN")])
    per_sample = table.at([[1, 0], [0, 1]])
    assert isinstance(per_sample, SampleMaterials) and len(per_sample) == 4
    assert per_sample.rows.tolist() == [1, 0, 0, 1]
    part = per_sample[1:3]
    assert part.table is table and part.rows.tolist() == [0, 0]


def test_a_viewer_is_needed_only_for_a_shiny_row_in_use_under_a_light():
    table = Materials.from_list([Material(ks=0.0), Material(ks=0.5)])
    lit, dark = Lighting(lights=(Light("SUN"),)), Lighting()
    assert table.shiny() and table.shiny([1, 1]) and not table.shiny([0, 0])
    assert lit.needs_viewer(table) and lit.needs_viewer(table, np.array([0, 1]))
    assert not lit.needs_viewer(table, np.array([0, 0]))
    assert not dark.needs_viewer(table)
    sample = SurfaceSamples(np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (2, 1)))
    np.testing.assert_allclose(
        illuminate(sample, table.at([0, 0]), lit), np.full((2, 3), 0.2 * 0.8 + 0.8 * 0.8), rtol=1e-6
    )
    with pytest.raises(ValueError, match="viewer"):
        illuminate(sample, table.at([0, 1]), lit)


# --- each entry's lobe, as its consumers use it ---------------------------------------------


@pytest.mark.parametrize("model_id", SPECULAR_IDS)
def test_each_models_lobe_and_its_bound_as_their_consumers_use_them(model_id):
    check_lobe(SPECULAR_MODELS[specular_index(model_id)])


# --- the power: repeated squaring for an integer n ------------------------------------------


def test_an_integer_exponent_is_one_whole_number_within_the_squaring_limit():
    from addon.shading.specular import SQUARING_LIMIT, integer_exponent

    assert integer_exponent(32.0) == 32 and integer_exponent(np.array([32.0])) == 32
    assert integer_exponent(np.full(5, 7.0)) == 7 and integer_exponent(0.0) == 0
    assert integer_exponent(float(SQUARING_LIMIT)) == SQUARING_LIMIT
    for other in (32.5, np.array([32.0, 8.0]), float(SQUARING_LIMIT + 1), -2.0, np.zeros(0), float("nan")):
        assert integer_exponent(other) is None, other


@pytest.mark.parametrize("n", [1, 2, 3, 5, 31, 32, 33, 100, 255, 10000])
def test_squaring_is_pow_within_its_rounding_and_never_smaller_for_a_larger_cosine(n):
    """The lobe raises an integer n by squaring: each of its ⌊log₂ n⌋ + popcount − 1 products
    rounds once, so it is within (2^⌈log₂ n⌉)·2^-53 of the exact power (relative); rounding is
    monotone, so sorted cosines give sorted powers (the bound's largest value holds)."""
    from addon.shading.specular import CLAMPED_POWER

    cosine = np.sort(np.concatenate([rng.uniform(0.0, 1.0, 4000), 1.0 - np.geomspace(1e-12, 1e-3, 200), [0.0, 1.0]]))
    lit = np.ones_like(cosine)
    got = CLAMPED_POWER.evaluate(cosine.copy(), np.array([float(n)]), lit, np.empty_like(cosine))
    exact = np.array([float(math.pow(c, n)) for c in cosine])  # the C library's pow, one value at a time
    rel = np.abs(got - exact) / np.where(exact > 0, exact, 1.0)
    assert rel.max() <= 2.0 ** (math.ceil(math.log2(n)) + 1 - 53), rel.max()
    assert np.all(np.diff(got) >= 0.0)
    highest, _ = CLAMPED_POWER.bound(cosine, np.zeros_like(cosine), np.full_like(cosine, float(n)))
    assert np.all(got <= highest)


def test_the_clamped_power_zeroes_what_is_unlit_or_not_a_number_whatever_the_exponent():
    from addon.shading.specular import CLAMPED_POWER

    cosine = np.array([0.5, 0.5, -0.5, 1.5, np.nan, 0.9, 0.0])
    n_dot_l = np.array([0.3, 0.0, 0.3, 0.3, 0.3, np.nan, 0.3])
    for shininess in (4.0, 4.5):
        got = CLAMPED_POWER.evaluate(cosine.copy(), np.array([shininess]), n_dot_l, np.empty(7))
        np.testing.assert_allclose(got, [0.5**shininess, 0, 0, 1, 0, 0, 0], rtol=1e-15, atol=0, err_msg=shininess)
