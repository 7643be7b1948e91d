"""Per-term outputs (spec, "Beyond the notes: terms"): the ambient, diffuse and specular terms
baked alone, split into one output per term, or packed into an image's channels, from the
operator, the sidebar, the preview, Live and the command line. Split terms add up to the
full bake; each is checked against the test's own evaluation of that term."""

import bpy
import numpy as np
import pytest

import scenes
from scenes import colors, select_only

pytestmark = pytest.mark.usefixtures("survives_reopen")

TERMS = ("AMBIENT", "DIFFUSE", "SPECULAR")
COEFFICIENTS = {"AMBIENT": "ka", "DIFFUSE": "kd", "SPECULAR": "ks"}


@pytest.fixture
def lit_sphere():
    sphere = scenes.uv_sphere(segments=16, rings=8)
    material = scenes.material("Terms", ka=0.3, kd=0.6, ks=0.7, shininess=15, diffuse_color=(0.8, 0.4, 0.2),
                               specular_color=(0.9, 1.0, 0.6))
    sphere.data.materials.append(material)
    scenes.point_light((1.5, -2.0, 2.0), intensity=1.5, color=(1.0, 0.9, 0.8))
    scenes.sun((-0.5, -0.3, 1.0), intensity=0.4)
    scenes.camera((0.5, -5.0, 1.5))
    bpy.context.scene.shading_models.ambient_color = (0.5, 0.6, 1.0)
    select_only(sphere)
    return sphere, material


def reference_term(obj, material, term):
    """The test's own equation at every vertex with the other terms' coefficients at 0."""
    settings = material.shading_models
    kept = {name: getattr(settings, name) for name in COEFFICIENTS.values()}
    try:
        for other, name in COEFFICIENTS.items():
            if other != term:
                setattr(settings, name, 0.0)
        normals, positions = scenes.face_average_normals(obj)
        scene = bpy.context.scene
        return np.array([scenes.reference_color(scene, material, p, n) for p, n in zip(positions, normals, strict=True)])
    finally:
        for name, value in kept.items():
            setattr(settings, name, value)


def test_split_terms_add_up_to_the_bake_and_each_is_its_term(lit_sphere, capfd):
    sphere, material = lit_sphere
    assert bpy.ops.shading_models.bake(name="Full") == {"FINISHED"}
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(name="Split", split_terms=True) == {"FINISHED"}
    assert "(split: ambient, diffuse, specular) into 'Split Ambient', 'Split Diffuse', 'Split Specular'" in capfd.readouterr().out
    parts = {t: colors(sphere.data, f"Split {t.title()}")[:, :3].astype(np.float64) for t in TERMS}
    full = colors(sphere.data, "Full")[:, :3]
    np.testing.assert_allclose(sum(parts.values()), full, rtol=1e-6, atol=1e-7)
    for term in TERMS:
        expected = reference_term(sphere, material, term)
        np.testing.assert_allclose(parts[term], expected, rtol=1e-5, atol=2e-6, err_msg=term)
        assert parts[term].max() > 0.05, f"the {term.lower()} term shows"
        assert bpy.ops.shading_models.bake(name=f"Only {term}", terms={term}) == {"FINISHED"}  # the term alone
        np.testing.assert_array_equal(colors(sphere.data, f"Only {term}")[:, :3], parts[term].astype(np.float32))
    assert bpy.ops.shading_models.bake(name="Direct", terms={"DIFFUSE", "SPECULAR"}) == {"FINISHED"}
    np.testing.assert_allclose(colors(sphere.data, "Direct")[:, :3], parts["DIFFUSE"] + parts["SPECULAR"], rtol=1e-6,
                               atol=1e-7)


def test_the_diffuse_and_ambient_terms_need_no_camera(lit_sphere):
    sphere, _ = lit_sphere
    bpy.data.objects.remove(bpy.data.objects["Camera"])
    with pytest.raises(RuntimeError, match="camera"):
        bpy.ops.shading_models.bake(name="Lit")
    assert bpy.ops.shading_models.bake(name="Matte", terms={"AMBIENT", "DIFFUSE"}) == {"FINISHED"}
    assert colors(sphere.data, "Matte")[:, :3].max() > 0.1


def test_an_image_bake_splits_into_an_image_per_term_and_packs_terms_into_channels(lit_sphere, tmp_path):
    size = 64
    options = dict(target="IMAGE", model="PHONG", resolution=size, margin=4)
    assert bpy.ops.shading_models.bake(name="Full", **options) == {"FINISHED"}
    assert bpy.ops.shading_models.bake(name="Split", split_terms=True, **options) == {"FINISHED"}
    parts = {t: scenes.image_pixels(f"Split {t.title()}").reshape(-1, 4) for t in TERMS}
    full = scenes.image_pixels("Full").reshape(-1, 4)
    for term in TERMS:
        np.testing.assert_array_equal(parts[term][:, 3], full[:, 3])  # the same texels, margin included
    assert bpy.ops.shading_models.bake(name="Files", split_terms=True, filepath=str(tmp_path / "bake.exr"),
                                       **options) == {"FINISHED"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bake_ambient.exr", "bake_diffuse.exr", "bake_specular.exr"]
    filled = full[:, 3] > 0
    added = sum(p[:, :3].astype(np.float64) for p in parts.values())
    np.testing.assert_allclose(added[filled], full[filled, :3], rtol=1e-6, atol=1e-7)
    assert bpy.ops.shading_models.bake(name="Packed", pack_r="DIFFUSE", pack_g="SPECULAR", pack_b="AMBIENT",
                                       **options) == {"FINISHED"}
    packed = scenes.image_pixels("Packed").reshape(-1, 4)
    np.testing.assert_array_equal(packed[:, 3], full[:, 3])
    for channel, term in enumerate(("DIFFUSE", "SPECULAR", "AMBIENT")):
        rgb = parts[term][:, :3].astype(np.float64)
        luminance = 0.2126 * rgb[:, 0] + 0.7152 * rgb[:, 1] + 0.0722 * rgb[:, 2]  # Rec. 709, written out
        np.testing.assert_allclose(packed[filled, channel], luminance[filled], rtol=1e-6, atol=1e-7, err_msg=term)
        assert packed[filled, channel].max() > 0.05
    assert bpy.ops.shading_models.bake(name="Two", pack_g="SPECULAR", **options) == {"FINISHED"}
    two = scenes.image_pixels("Two").reshape(-1, 4)
    assert np.all(two[:, 0] == 0) and np.all(two[:, 2] == 0), "an Empty channel holds 0"


@pytest.mark.parametrize(("options", "message"), [
    (dict(pack_r="DIFFUSE", split_terms=True), "choose one"),
    (dict(pack_r="SPECULAR", terms={"DIFFUSE"}), "Terms leaves out"),
    (dict(terms=set()), "at least one term"),
])
def test_terms_that_do_not_go_together_are_refused_and_nothing_is_written(lit_sphere, options, message):
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.shading_models.bake(target="IMAGE", name="Refused", resolution=64, **options)
    assert not [i for i in bpy.data.images if i.name.startswith("Refused")]


def test_the_preview_shows_each_term_in_its_own_tile(lit_sphere, addon_module):
    from sheets import sheet_tile

    render = bpy.context.scene.render
    render.resolution_x = render.resolution_y = 64
    assert bpy.ops.shading_models.preview(models={"PHONG"}, resolution=64, samples="1") == {"FINISHED"}
    full = sheet_tile(addon_module, 0, 1, 64, 64).copy()
    assert bpy.ops.shading_models.preview(models={"PHONG"}, resolution=64, samples="1", split_terms=True) == {"FINISHED"}
    tiles = [sheet_tile(addon_module, k, 3, 64, 64) for k in range(3)]
    covered = full[..., 3] > 0
    assert covered.sum() > 500
    added = sum(t[..., :3].astype(np.float64) for t in tiles)
    np.testing.assert_allclose(added[covered], full[covered, :3], rtol=1e-5, atol=1e-6)


def test_the_sidebar_passes_its_terms_to_the_bake_and_the_preview(lit_sphere):
    from panel_draw import Context, draw

    settings = bpy.context.scene.shading_models
    settings.terms, settings.split_terms = {"DIFFUSE", "SPECULAR"}, True
    log = draw("SHADING_MODELS_PT_sidebar", Context(scene=bpy.context.scene))
    assert ("prop", "terms") in log and ("prop", "split_terms") in log
    passed = dict(entry for kind, entry in log if kind == "settings")
    for operator in ("shading_models.bake", "shading_models.preview"):
        assert passed[operator]["terms"] == {"DIFFUSE", "SPECULAR"} and passed[operator]["split_terms"] is True


def test_live_keeps_the_split_terms_baked(lit_sphere, installed):
    live = installed("addon.live")
    sphere, material = lit_sphere
    bpy.context.scene.shading_models.split_terms = True
    try:
        assert bpy.ops.shading_models.live(action="ON", in_background=True) == {"FINISHED"}
        before = colors(sphere.data, "Gouraud Specular").copy()
        material.shading_models.ks = 0.2
        live.tick()
        after = colors(sphere.data, "Gouraud Specular")
        np.testing.assert_allclose(after[:, :3], before[:, :3] * 0.2 / 0.7, rtol=1e-5, atol=1e-7)
        assert {"Gouraud Ambient", "Gouraud Diffuse"} <= set(sphere.data.color_attributes.keys())
    finally:
        live.stop()


def test_the_command_line_takes_the_terms_from_the_operators_properties(lit_sphere, installed):
    # The CLI derives its options from the operators' RNA: the terms are there without a line
    # of CLI code. Parsed as `blender -b FILE --command shading_models bake …` parses them.
    parser = installed("addon.cli.parser")
    invocation = installed("addon.cli.invocation").blender_invocation()
    one_file = installed("addon.cli.one_file")
    commands = installed("addon.cli.commands").COMMANDS
    args = parser.parse(["bake", "--terms", "diffuse", "specular", "--split-terms", "--name", "CLI"], invocation)
    kwargs = one_file.operator_props(args, commands["bake"].properties())
    assert kwargs["terms"] == {"DIFFUSE", "SPECULAR"} and kwargs["split_terms"] is True
    select_only(bpy.data.objects["Sphere"])
    assert bpy.ops.shading_models.bake(**kwargs) == {"FINISHED"}
    names = set(bpy.data.objects["Sphere"].data.color_attributes.keys())
    assert {"CLI Diffuse", "CLI Specular"} <= names and "CLI Ambient" not in names
    args = parser.parse(["bake", "--target", "image", "--pack-r", "diffuse", "--pack-b", "ambient"], invocation)
    kwargs = one_file.operator_props(args, commands["bake"].properties())
    assert (kwargs["pack_r"], kwargs["pack_b"]) == ("DIFFUSE", "AMBIENT")


def test_split_terms_say_which_attribute_passes_1_and_count_its_values_alone(capfd):
    """The warning named the first attribute (the ambient term, which passed 1 nowhere) with
    the count of all three (a stranger's pass); now a line per attribute that passes 1."""
    sphere = scenes.shiny_sphere()
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="S", split_terms=True) == {"FINISHED"}
    said = capfd.readouterr().out
    for term in ("Ambient", "Diffuse", "Specular"):
        values = colors(sphere.data, f"S {term}")[:, :3]
        above = int((values > 1.0).sum())
        line = f"of {values.size:,} values of 'S {term}' are above 1"
        if above:
            assert f"{above:,} {line}" in said, said
        else:
            assert line not in said, said
    assert int((colors(sphere.data, "S Diffuse")[:, :3] > 1.0).sum()) > 0, "the scene passes 1 somewhere"
