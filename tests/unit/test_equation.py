"""The equation's one sum (addon/shading/equation.py) and its two seams, looped over the
registries: the terms (ambient, diffuse, specular), which every model returns alone, split
or added up from one pass, and the factors given per sample (shadows' V_l, ambient
occlusion's A), which every model asks for where it lights (spec, "Beyond the notes")."""

import numpy as np
import pytest

from addon.shading.equation import EQUATION_TERMS, FULL, TERM_IDS, TERMS, Accumulator, Outputs
from addon.shading.illumination import Light, Lighting, SampleFactors, SurfaceSamples, Viewer, illuminate
from addon.shading.lighting import LIGHT_FACTORS
from addon.shading.materials import Material, Materials
from addon.shading.models import EVALUATED_AT, MODELS, Surface
from addon.shading.normals import vertex_normals
from addon.shading.raster import UVRaster
from geometry import mesh_of

XS, YS = np.meshgrid(np.linspace(0, 3, 5), np.linspace(0, 2, 4))
POSITIONS = np.stack([XS.ravel(), YS.ravel(), 0.4 * np.sin(XS.ravel() * 2) * np.cos(YS.ravel() * 2)], 1)
QUADS = [(j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i + 1, (j + 1) * 5 + i) for j in range(3) for i in range(4)]
LIGHTS = (
    Light("POINT", color=(1.0, 0.9, 0.8), position=(1.5, 1.0, 2.0)),
    Light("SUN", axis=(0.3, -0.2, 1.0), color=(0.3, 0.4, 0.5)),
    Light("SPOT", color=(0.6, 0.6, 1.0), position=(0.5, 0.5, 3.0), axis=(0.0, 0.0, 1.0), spot_size=1.2, spot_blend=0.5),
)
MATERIALS = [Material(ka=0.3), Material(ka=0.2, diffuse_color=(0.2, 0.5, 0.9), ks=0.7, shininess=9, specular_model="BLINN")]


def surface(outputs=FULL, given=None, lights=LIGHTS, tolerance=1.0 / 255.0):
    mesh = mesh_of(POSITIONS, QUADS, face_material=[f % 2 for f in range(len(QUADS))])
    count = len(QUADS)
    triangles = np.array([(4 * f, 4 * f + 1, 4 * f + 2) for f in range(count)] + [(4 * f, 4 * f + 2, 4 * f + 3) for f in range(count)])
    normals, _ = vertex_normals(mesh)
    lighting = Lighting(lights=lights, viewer=Viewer(position=(1.0, -3.0, 4.0)), attenuation=(1.0, 0.1, 0.05))
    return Surface(mesh, Materials.from_list(MATERIALS), lighting, vertex_normals=normals, triangles=triangles,
                   triangle_face=np.array(list(range(count)) * 2), fast_phong_tolerance=tolerance, outputs=outputs,
                   given=given)


def samples(s: Surface, size=40):
    uv = s.mesh.positions[s.mesh.corner_verts, :2] / (3.0, 2.0)
    chunks = list(UVRaster(uv[s.triangles], size, size).chunks())
    return np.concatenate([c.triangle for c in chunks]), np.concatenate([c.bary for c in chunks])


def every_model(s: Surface):
    """Each model's vertex colours and its samples inside triangles, by model."""
    tri, bary = samples(s)
    return {m: (MODELS[m].at_vertices(s).colors, MODELS[m].shader(s)(tri, bary)) for m in MODELS}


def test_the_terms_are_the_registry_and_outputs_keep_their_order():
    assert TERM_IDS == ("AMBIENT", "DIFFUSE", "SPECULAR", "OCCLUSION")
    assert [t.per_light for t in TERMS] == [False, True, True, False]
    # The illumination I is the sum of the first three; ambient occlusion's A is a term of its own.
    assert EQUATION_TERMS == ("AMBIENT", "DIFFUSE", "SPECULAR") and [t.alone for t in TERMS] == [False] * 3 + [True]
    assert FULL.groups == (EQUATION_TERMS,) and FULL.width == 3
    assert Outputs.choose(["SPECULAR", "AMBIENT"]).groups == (("AMBIENT", "SPECULAR"),)
    assert Outputs.choose(TERM_IDS, split=True).groups == (("AMBIENT",), ("DIFFUSE",), ("SPECULAR",), ("OCCLUSION",))
    assert Outputs((("SPECULAR",), ("DIFFUSE",))).columns(1) == slice(3, 6)
    for bad in ((), ((),), (("GLOSS",),), (("AMBIENT", "OCCLUSION"),)):
        with pytest.raises(ValueError):
            Outputs(bad)


def test_the_accumulator_adds_each_term_into_every_group_that_holds_it():
    weights = {"AMBIENT": np.array([[1.0], [2.0], [3.0]]), "DIFFUSE": np.full((3, 2), 0.5), "SPECULAR": np.ones((3, 1))}
    total = Accumulator(Outputs((("AMBIENT", "DIFFUSE"), ("DIFFUSE",), ("SPECULAR",))), 2, weights)
    total.unlit("AMBIENT", np.array([[1.0], [1.0], [1.0]]))
    total.light("DIFFUSE", np.array([1.0, 2.0]), np.array([[2.0], [2.0], [2.0]]))
    result = total.result()
    np.testing.assert_array_equal(result[0:3], [[2.0, 3.0], [3.0, 4.0], [4.0, 5.0]])
    np.testing.assert_array_equal(result[3:6], [[1.0, 2.0]] * 3)
    np.testing.assert_array_equal(result[6:9], 0.0)  # nothing added: zero


@pytest.mark.parametrize("tolerance", [1.0 / 255.0, np.inf])
def test_split_terms_add_up_to_the_full_bake_for_every_model(tolerance):
    full = every_model(surface(tolerance=tolerance))
    split = every_model(surface(Outputs.choose(EQUATION_TERMS, split=True), tolerance=tolerance))
    for model in MODELS:
        for whole, parts in zip(full[model], split[model], strict=True):
            assert parts.shape == (len(whole), 9)
            added = parts[:, 0:3].astype(np.float64) + parts[:, 3:6] + parts[:, 6:9]
            np.testing.assert_allclose(added, whole, rtol=3e-7, atol=1e-7, err_msg=model)
            for k, term in enumerate(EQUATION_TERMS):  # each term is that term alone
                alone = every_model(surface(Outputs.choose([term]), tolerance=tolerance))[model]
                index = 0 if whole is full[model][0] else 1
                np.testing.assert_array_equal(parts[:, 3 * k:3 * k + 3], alone[index], err_msg=f"{model} {term}")
            assert np.all(parts[:, 6:9].max(axis=0) > 0.05), f"{model}: the specular term shows"


def test_a_bake_of_the_diffuse_term_needs_no_camera():
    s = surface(Outputs.choose(["AMBIENT", "DIFFUSE"]))
    blind = Surface(s.mesh, s.materials, Lighting(LIGHTS, attenuation=(1.0, 0.1, 0.05)), s.vertex_normals, s.triangles,
                    s.triangle_face, outputs=s.outputs)
    tri, bary = samples(s)
    for model in MODELS:
        np.testing.assert_array_equal(MODELS[model].shader(blind)(tri, bary), MODELS[model].shader(s)(tri, bary))
    with pytest.raises(ValueError, match="viewer"):
        MODELS["PHONG"].shader(Surface(s.mesh, s.materials, blind.lighting, s.vertex_normals, s.triangles,
                                       s.triangle_face))(tri, bary)


class Given:
    """Factors given per sample: light 0 hidden where x < 1.5 (a shadow), ambient halved where
    y > 1; records where it was asked, as (N, 3) positions."""


    def __init__(self):
        self.asked = []

    def __call__(self, positions, normals):
        self.asked.append(np.array(positions))
        visibility = np.ones((len(LIGHTS), len(positions)))
        visibility[0] = positions[:, 0] >= 1.5
        return SampleFactors(visibility, np.where(positions[:, 1] > 1.0, 0.5, 1.0))


def evaluation_points(s: Surface, evaluated_at: str, tri, bary) -> np.ndarray:
    """Where a model evaluated at ``evaluated_at`` lights the samples ``tri, bary`` (its
    shader's set-up and calls together), as (N, 3) positions; fails on a place it does not know."""
    mesh = s.mesh
    corners = mesh.positions[mesh.corner_verts]
    if evaluated_at == "FACE_CENTROID":
        return mesh.face_centroids
    if evaluated_at == "VERTEX":
        return corners
    if evaluated_at in ("SAMPLE", "HELD_AT_CENTROID"):
        return np.einsum("sk,skd->sd", bary, corners[s.triangles[tri]])
    raise AssertionError(f"a model evaluated at {evaluated_at!r}, which this test does not know")


def test_every_model_multiplies_in_the_factors_given_where_it_lights():
    # The seam shadows and ambient occlusion plug into: per light V_l, per sample A, asked
    # for at the points the model evaluates the equation at.
    assert [f.id for f in LIGHT_FACTORS if not f.held] == ["VISIBILITY"]
    split = Outputs.choose(EQUATION_TERMS, split=True)
    plain = surface(split, tolerance=np.inf)
    tri, bary = samples(plain)
    for model, spec in MODELS.items():
        given = Given()
        got = MODELS[model].shader(surface(split, given=given, tolerance=np.inf))(tri, bary)
        asked = np.concatenate(given.asked)
        expected = evaluation_points(plain, spec.evaluated_at, tri, bary)
        np.testing.assert_allclose(np.unique(asked.round(9), axis=0), np.unique(expected.round(9), axis=0),
                                   atol=1e-9, err_msg=f"{model} asked for its factors elsewhere")
        unshadowed = MODELS[model].shader(plain)(tri, bary)
        if spec.evaluated_at in ("SAMPLE", "HELD_AT_CENTROID"):  # the factors at each sample itself
            half = expected[:, 1] > 1.0
            np.testing.assert_allclose(got[half, 0:3], 0.5 * unshadowed[half, 0:3], rtol=1e-6, err_msg=model)
            np.testing.assert_array_equal(got[~half, 0:3], unshadowed[~half, 0:3])
        # The diffuse and specular terms lose light 0 somewhere, never gain.
        assert np.all(got[:, 3:] <= unshadowed[:, 3:] * (1 + 1e-6) + 1e-7), model
        assert np.any(got[:, 3:6] < unshadowed[:, 3:6] - 1e-3), f"{model}: the shadow shows"
    # Where it is lit everywhere and the ambient is whole, the factors change nothing.
    ones = every_model(surface(given=lambda p, n: SampleFactors(np.ones((len(LIGHTS), len(p))), np.ones(len(p))),
                               tolerance=np.inf))
    alone = every_model(surface(tolerance=np.inf))
    for model in MODELS:
        for a, b in zip(ones[model], alone[model], strict=True):
            np.testing.assert_array_equal(a, b, err_msg=model)


def test_a_light_hidden_everywhere_is_a_light_taken_away():
    dark = every_model(surface(given=lambda p, n: SampleFactors(np.array([np.zeros(len(p)), np.ones(len(p)),
                                                                           np.ones(len(p))])), tolerance=np.inf))
    without = every_model(surface(lights=LIGHTS[1:], tolerance=np.inf))
    for model in MODELS:
        for a, b in zip(dark[model], without[model], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7, err_msg=model)


def test_the_exact_equation_takes_the_factors_with_its_samples():
    points = POSITIONS
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    table = Materials.from_list(MATERIALS)
    lighting = Lighting(LIGHTS, viewer=Viewer(position=(1.0, -3.0, 4.0)))
    rows = table.at(np.zeros(len(points), int))
    a = np.linspace(0.0, 1.0, len(points))
    factors = SampleFactors(None, a)
    ambient = illuminate(SurfaceSamples(points, normals, factors), rows, lighting, Outputs.choose(["AMBIENT"]))
    np.testing.assert_allclose(ambient, np.outer(a, 0.3 * np.array(MATERIALS[0].diffuse_color)), rtol=1e-6)
    assert set(EVALUATED_AT) == {m.evaluated_at for m in MODELS.values()}
