"""docs/architecture.md's walkthrough, run: a shading model, a specular model and a term, each
written as one module's worth of code and one registry entry, added here for the test's
length, and checked by the same code that checks the registered ones (registry_checks)."""

from dataclasses import replace

import numpy as np

from addon.shading import equation, models, specular
from addon.shading.equation import Outputs
from addon.shading.illumination import Light, Lighting, SampleFactors, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials
from addon.shading.models import MODELS, PhongShader, ShadingModel, Surface, gouraud_at_vertices
from addon.shading.normals import vertex_normals
from geometry import mesh_of
from registries import register_specular_model
from registry_checks import LOBE_FORMULAS, check_bound_holds, check_lobe

# --- a shading model: cel shading (addon/shading/cel.py) -----------------------------------------

BANDS = 4


class CelShader(PhongShader):
    """CEL: Phong's colours at every sample, quantised to ``BANDS`` levels per channel."""

    def __call__(self, triangle, bary):
        return (np.floor(super().__call__(triangle, bary) * BANDS) / BANDS).astype(np.float32)


def cel_at_vertices(surface):
    colors = gouraud_at_vertices(surface)
    return replace(colors, colors=(np.floor(colors.colors * BANDS) / BANDS).astype(np.float32))


CEL = ShadingModel("CEL", "Cel", "Phong quantised to bands, for a cartoon look", True, "SAMPLE", cel_at_vertices,
                   CelShader)


def strip_surface(outputs=equation.FULL):
    xs, ys = np.meshgrid(np.linspace(0, 3, 5), np.linspace(0, 2, 4))
    positions = np.stack([xs.ravel(), ys.ravel(), 0.4 * np.sin(xs.ravel() * 2) * np.cos(ys.ravel() * 2)], 1)
    quads = [(j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i + 1, (j + 1) * 5 + i) for j in range(3) for i in range(4)]
    mesh = mesh_of(positions, quads)
    normals, _ = vertex_normals(mesh)
    triangles = np.array([(4 * f, 4 * f + 1, 4 * f + 2) for f in range(12)] + [(4 * f, 4 * f + 2, 4 * f + 3) for f in range(12)])
    lighting = Lighting((Light("POINT", position=(1.5, 1.0, 2.0)),), viewer=Viewer(position=(1.0, -3.0, 4.0)))
    return Surface(mesh, Materials.from_list([Material(ks=0.8, shininess=12)]), lighting, vertex_normals=normals,
                   triangles=triangles, triangle_face=np.arange(24) % 12, outputs=outputs)


def test_a_shading_model_is_one_class_and_one_entry(monkeypatch):
    monkeypatch.setitem(models.MODELS, "CEL", CEL)
    surface = strip_surface(Outputs.choose(equation.EQUATION_TERMS, split=True))
    tri = np.repeat(np.arange(24), 10)
    bary = np.random.default_rng(4).dirichlet((1.0, 1.0, 1.0), len(tri))
    cel = MODELS["CEL"].shader(surface)(tri, bary)
    phong = MODELS["PHONG"].shader(surface)(tri, bary)
    assert cel.shape == phong.shape == (len(tri), 9), "one pass, every group of terms"
    np.testing.assert_array_equal(cel, np.floor(phong * BANDS) / BANDS)
    assert len(np.unique(cel)) <= BANDS * 3 + 1
    assert MODELS["CEL"].at_vertices(surface).colors.shape[1] == 9


# --- a specular model: normalised Blinn-Phong ------------------------------------------------------


def _normalised_power(cosine, shininess, n_dot_l, out):
    """``(n + 8)/8 · (N·H)^n``: the clamped power, scaled to conserve energy."""
    specular.CLAMPED_POWER.evaluate(cosine, shininess, n_dot_l, out)
    out *= (np.asarray(shininess) + 8.0) / 8.0
    return out


def _normalised_power_bound(top, error, shininess):
    highest, bound = specular.CLAMPED_POWER.bound(top, error, shininess)
    scale = (np.asarray(shininess) + 8.0) / 8.0
    return highest * scale, bound * scale


NORMALISED_POWER = specular.Lobe("NORMALISED_POWER", _normalised_power, _normalised_power_bound)
BLINN_NORMALISED = replace(specular.SPECULAR_MODELS[specular.specular_index("BLINN")], id="BLINN_NORMALISED",
                           label="Blinn (normalised)", lobe=NORMALISED_POWER)


def test_a_specular_model_is_one_entry_with_its_lobe_and_bound(monkeypatch):
    index = register_specular_model(monkeypatch, BLINN_NORMALISED)
    monkeypatch.setitem(LOBE_FORMULAS, "NORMALISED_POWER", lambda c, n: (np.asarray(n) + 8.0) / 8.0 * c**n)
    check_lobe(specular.SPECULAR_MODELS[index])
    for seed in range(3):
        check_bound_holds("BLINN_NORMALISED", seed)
    table = Materials.from_list([Material(ka=0, kd=0, ks=1, shininess=8, specular_model="BLINN"),
                                 Material(ka=0, kd=0, ks=1, shininess=8, specular_model="BLINN_NORMALISED")])
    lighting = Lighting((Light("SUN", axis=(0.0, 0.3, 1.0)),), viewer=Viewer(direction=(0.0, -0.3, 1.0)))
    up = SurfaceSamples(np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (2, 1)))
    blinn, normalised = illuminate(up, table.at([0, 1]), lighting)
    np.testing.assert_allclose(normalised, blinn * (8.0 + 8.0) / 8.0, rtol=1e-6)


# --- a term: the ambient occlusion on its own ----------------------------------------------------
# The walkthrough's example went in as written (issue 23): one entry of TERMS, alone=True
# because A is not a part of the illumination. Here it is checked as the registry holds it.


def test_a_term_is_one_entry():
    occlusion = equation.term("OCCLUSION")
    assert occlusion.alone and not occlusion.per_light and "OCCLUSION" not in equation.EQUATION_TERMS
    outputs = Outputs.choose(["AMBIENT", "OCCLUSION"], split=True)
    points = np.zeros((5, 3))
    a = np.linspace(0.0, 1.0, 5)
    samples = SurfaceSamples(points, np.tile([0.0, 0.0, 1.0], (5, 1)), SampleFactors(None, a, a))
    table = Materials.from_list([Material(ka=0.5, diffuse_color=(0.2, 0.4, 0.8))])
    got = illuminate(samples, table.at(np.zeros(5, int)), Lighting(ambient=(1.0, 1.0, 1.0)), outputs)
    np.testing.assert_allclose(got[:, 3:6], np.repeat(a[:, None], 3, axis=1))  # the term: A itself
    np.testing.assert_allclose(got[:, 0:3], np.outer(a, [0.1, 0.2, 0.4]))  # the ambient term, times A
    # A multiplies the ambient term only when it is given for it (the Ambient Occlusion option):
    apart = SurfaceSamples(points, samples.normals, SampleFactors(None, None, a))
    got = illuminate(apart, table.at(np.zeros(5, int)), Lighting(ambient=(1.0, 1.0, 1.0)), outputs)
    np.testing.assert_allclose(got[:, 0:3], np.tile([0.1, 0.2, 0.4], (5, 1)))
    np.testing.assert_allclose(got[:, 3:6], np.repeat(a[:, None], 3, axis=1))
