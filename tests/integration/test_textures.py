"""Od from the material: the Base Color's value, or the Image Texture driving it (spec, "Illumination").

The materials here reflect ambient light only (ka = 1, kd = ks = 0, no lights, Ia = 1),
so every sample's colour is its Od. Image tests bake at the texture's own resolution
through a UV map that is the identity or a mirror of the texture's, so each texel centre
is a texture texel centre: Od is that texel as Blender holds it (decoded when 8-bit
sRGB), read here from the image's pixels. Every image test saves the file and opens it
again before baking. How the texture is sampled between texel centres, and at its
borders, is checked against Cycles in test_cycles.py.
"""

import bpy
import numpy as np
import pytest

import scenes
from scenes import colors, select_only

# Every image these tests make must survive saving the .blend and opening it again.
pytestmark = pytest.mark.usefixtures("survives_reopen")

W, H = 8, 6
AMBIENT = {"ka": 1.0, "kd": 0.0, "ks": 0.0}


def bake(**options):
    return bpy.ops.shading_models.bake(**options)


def baked_image(name):
    """A baked image's linear RGB: ``name`` as given to the bake, or the model's label of a
    bake without a name (its image is '<Model>_<object>')."""
    if name not in bpy.data.images:
        [name] = [i.name for i in bpy.data.images if i.name.startswith(name + "_")]
    return scenes.image_pixels(name)[..., :3].astype(np.float64)


def expected_od(image_name, srgb=True):
    pixels = scenes.image_pixels(image_name)[..., :3]
    return scenes.srgb_decode(pixels) if srgb else pixels.astype(np.float64)


def test_od_is_the_base_color_by_default_and_the_custom_colour_when_asked():
    sphere = scenes.uv_sphere()
    mat = scenes.material("Plain", **AMBIENT)
    assert mat.shading_models.diffuse_source == "BASE_COLOR"
    if mat.node_tree is None:
        mat.use_nodes = True
    principled = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    principled.inputs["Base Color"].default_value = (0.2, 0.5, 0.7, 1.0)
    mat.shading_models.diffuse_color = (0.9, 0.1, 0.1)
    sphere.data.materials.append(mat)
    select_only(sphere)
    assert bake() == {"FINISHED"}
    np.testing.assert_allclose(colors(sphere.data, "Gouraud")[:, :3], np.tile([0.2, 0.5, 0.7], (len(sphere.data.vertices), 1)), rtol=1e-6)
    mat.shading_models.diffuse_source = "CUSTOM"
    assert bake() == {"FINISHED"}
    np.testing.assert_allclose(colors(sphere.data, "Gouraud")[:, :3], np.tile([0.9, 0.1, 0.1], (len(sphere.data.vertices), 1)), rtol=1e-6)


@pytest.mark.skipif(bpy.app.version >= (5, 0, 0), reason="Blender 5 materials always use their nodes")
def test_a_material_without_nodes_gives_its_viewport_colour():
    sphere = scenes.uv_sphere()
    mat = scenes.material("NoNodes", **AMBIENT)
    mat.use_nodes = False
    mat.diffuse_color = (0.3, 0.6, 0.1, 1.0)
    sphere.data.materials.append(mat)
    select_only(sphere)
    assert bake() == {"FINISHED"}
    np.testing.assert_allclose(colors(sphere.data, "Gouraud")[:, :3], np.tile([0.3, 0.6, 0.1], (len(sphere.data.vertices), 1)), rtol=1e-6)


@pytest.mark.parametrize("kind", ["PACKED", "FILE", "GENERATED"])
@pytest.mark.parametrize("model", ["FLAT", "GOURAUD", "PHONG", "FAST_PHONG"])
def test_an_image_bake_reads_the_texture_at_each_texel(kind, model, tmp_path):
    plane = scenes.uv_plane(cuts=1, uv_maps={"Mirrored": lambda uv: uv * (-1, 1) + (1, 0)})
    if kind == "GENERATED":
        # In memory only: the .blend keeps how to make it, not its pixels; a colour grid.
        img = bpy.data.images.new("Albedo", W, H, alpha=True)
        img.generated_type = "COLOR_GRID"
    else:
        img = scenes.image("Albedo", scenes.pattern(W, H), kind, tmp_path)
    plane.data.materials.append(scenes.textured_material("Textured", img, "Linear", uv_map="Mirrored", **AMBIENT))
    scenes.reopen(tmp_path / "textured.blend")
    select_only(bpy.data.objects["Plane"])
    assert bake(target="IMAGE", model=model, width=W, height=H, margin=0, uv_map="UVMap") == {"FINISHED"}
    stored = scenes.image_pixels("Albedo")[..., :3].astype(np.float64)
    texture = expected_od("Albedo")[:, ::-1]  # the texture's UVs are the bake's mirrored in u
    got = baked_image(model.replace("_", " ").title()).reshape(-1, 3)
    if model in ("FLAT", "GOURAUD"):
        if model == "FLAT":  # Od at the quad's centroid, UV (½, ½): the corner of the 4 middle texels
            four = stored[H // 2 - 1 : H // 2 + 1, W // 2 - 1 : W // 2 + 1]
        else:  # Od at each corner, UV 0 or 1 in u and v: REPEAT makes each the corner of the 4 corner texels
            four = stored[[0, -1]][:, [0, -1]]
        expected = scenes.srgb_decode(four.reshape(-1, 3).mean(axis=0))  # interpolated as stored, then decoded
        np.testing.assert_allclose(got, np.tile(expected, (W * H, 1)), atol=2e-6)
        assert np.ptp(four.reshape(-1, 3), axis=0).max() > 0.01  # the four differ: a real interpolation
    else:
        got = got.reshape(H, W, 3)
        np.testing.assert_allclose(got, texture, atol=2e-6)
        assert len(np.unique(np.round(got.reshape(-1, 3), 5), axis=0)) > W * H // 2


def test_a_float_texture_is_read_linear_and_a_non_color_one_as_stored(tmp_path):
    plane = scenes.uv_plane()
    values = scenes.pattern(W, H, seed=3)
    bright = values.copy()
    bright[..., :3] *= 1.5  # colours above 1, alpha 1
    float_image = scenes.image("Float", bright, "PACKED", float_buffer=True)
    scenes.image("Data", values, "FILE", tmp_path, colour_space="Non-Color").use_fake_user = True
    plane.data.materials.append(scenes.textured_material("FloatTex", float_image, "Closest", **AMBIENT))
    scenes.reopen(tmp_path / "float.blend")
    select_only(bpy.data.objects["Plane"])
    assert bake(target="IMAGE", model="PHONG", width=W, height=H, margin=0, name="F") == {"FINISHED"}
    np.testing.assert_allclose(baked_image("F"), expected_od("Float", srgb=False), atol=1e-6)
    assert baked_image("F").max() > 1.0  # float textures are not clamped
    mat = bpy.data.materials["FloatTex"]
    mat.node_tree.nodes["Albedo"].image = bpy.data.images["Data"]
    assert bake(target="IMAGE", model="PHONG", width=W, height=H, margin=0, name="D") == {"FINISHED"}
    np.testing.assert_allclose(baked_image("D"), expected_od("Data", srgb=False), atol=1e-6)
    assert bpy.data.images["Data"].colorspace_settings.name == "Non-Color"


def test_vertex_colours_are_the_texture_at_each_corner_and_split_corners_only_where_they_differ(tmp_path):
    pixels = scenes.pattern(W, H, seed=1)
    img = scenes.image("Albedo", pixels, "PACKED")
    # A 2×2 grid; texture UVs are the bake UVs scaled into the texture's texel centres,
    # continuous (one UV per vertex), then a copy with a seam (one quad moved).
    shrink = lambda uv: uv * ((W - 1) / W, (H - 1) / H) + (0.5 / W, 0.5 / H)  # noqa: E731
    plane = scenes.uv_plane(cuts=2, uv_maps={"Tex": shrink})
    plane.data.materials.append(scenes.textured_material("Textured", img, "Linear", uv_map="Tex", **AMBIENT))
    scenes.reopen(tmp_path / "corners.blend")
    plane = bpy.data.objects["Plane"]
    select_only(plane)
    assert bake(model="GOURAUD") == {"FINISHED"}
    assert plane.data.color_attributes["Gouraud"].domain == "POINT"
    uv = texture_uvs(plane.data)
    corner_verts = np.array([loop.vertex_index for loop in plane.data.loops])
    stored = scenes.image_pixels("Albedo")[..., :3].astype(np.float64)

    def bilinear(u, v):  # the spec's Linear lookup at (u, v), in stored values, then decoded
        x, y = u * W - 0.5, v * H - 0.5
        i, j = int(np.floor(x)), int(np.floor(y))
        tx, ty = x - i, y - j
        at = lambda a, b: stored[b % H, a % W]  # noqa: E731
        mixed = (1 - ty) * ((1 - tx) * at(i, j) + tx * at(i + 1, j)) + ty * ((1 - tx) * at(i, j + 1) + tx * at(i + 1, j + 1))
        return scenes.srgb_decode(mixed)

    per_vertex = np.zeros((len(plane.data.vertices), 3))
    for corner, vertex in enumerate(corner_verts):
        per_vertex[vertex] = bilinear(*uv[corner])
    np.testing.assert_allclose(colors(plane.data, "Gouraud")[:, :3], per_vertex, atol=2e-6)
    # A seam: move the first face's texture UVs, so its corners read other texels.
    first = plane.data.polygons[0]
    for corner in range(first.loop_start, first.loop_start + first.loop_total):
        plane.data.uv_layers["Tex"].data[corner].uv = (uv[corner] * 0.5 + 0.25).tolist()
    assert bake(model="GOURAUD") == {"FINISHED"}
    assert plane.data.color_attributes["Gouraud"].domain == "CORNER"
    moved = texture_uvs(plane.data)
    expected = np.array([bilinear(*moved[c]) for c in range(len(corner_verts))])
    np.testing.assert_allclose(colors(plane.data, "Gouraud")[:, :3], expected, atol=2e-6)
    # FLAT: each face's corners carry its one colour, Od at its centroid's UV.
    assert bake(model="FLAT") == {"FINISHED"}
    flat = colors(plane.data, "Flat")[:, :3]
    for face in plane.data.polygons:
        corners = list(range(face.loop_start, face.loop_start + face.loop_total))
        np.testing.assert_allclose(flat[corners], np.tile(bilinear(*moved[corners].mean(axis=0)), (4, 1)), atol=2e-6)


def texture_uvs(mesh, name="Tex"):
    uv = np.empty(len(mesh.loops) * 2, np.float32)
    mesh.uv_layers[name].data.foreach_get("uv", uv)
    return uv.reshape(-1, 2).astype(np.float64)


def test_udim_tiles_are_chosen_by_the_uvs_integer_part(tmp_path):
    # Three tiles as files albedo.1001.png, albedo.1002.png, albedo.1011.png, one pattern each.
    tiles = {1001: scenes.pattern(W, H, 11), 1002: scenes.pattern(W, H, 12), 1011: scenes.pattern(W, H, 13)}
    for number, pixels in tiles.items():
        img = scenes.image(f"albedo.{number}", pixels, "FILE", tmp_path)
        bpy.data.images.remove(img)
    img = bpy.data.images.load(str(tmp_path / "albedo.1001.png"))
    img.source = "TILED"
    img.name = "Albedo"
    assert sorted(t.number for t in img.tiles) == [1001, 1002, 1011]
    # The texture's UVs span u in [0, 2), v in [0, 2): tiles 1001, 1002, 1011 and the missing 1012.
    plane = scenes.uv_plane(cuts=2, uv_maps={"Tiles": lambda uv: uv * 2})
    plane.data.materials.append(scenes.textured_material("Tiled", img, "Closest", uv_map="Tiles", **AMBIENT))
    scenes.reopen(tmp_path / "udim.blend")
    select_only(bpy.data.objects["Plane"])
    assert bake(target="IMAGE", model="PHONG", width=2 * W, height=2 * H, margin=0) == {"FINISHED"}
    got = baked_image("Phong")
    for (tu, tv), number in {(0, 0): 1001, (1, 0): 1002, (0, 1): 1011}.items():
        np.testing.assert_allclose(got[tv * H : (tv + 1) * H, tu * W : (tu + 1) * W], scenes.srgb_decode(tiles[number][..., :3]), atol=2e-6)
    np.testing.assert_array_equal(got[H:, W:], np.tile([1.0, 0.0, 1.0], (H, W, 1)))  # missing tile 1012: magenta


def test_generated_and_packed_udim_tiles_are_read_too(tmp_path):
    img = bpy.data.images.new("Tiles", W, H, alpha=True, tiled=True)
    img.pixels.foreach_set(scenes.pattern(W, H, 4).ravel())  # tile 1001
    with bpy.context.temp_override(edit_image=img):
        assert bpy.ops.image.tile_add(number=1002, fill=True, color=(0.2, 0.4, 0.6, 1.0), width=W, height=H) == {"FINISHED"}
    plane = scenes.uv_plane(uv_maps={"Tiles": lambda uv: uv * (2, 1)})
    plane.data.materials.append(scenes.textured_material("Tiled", img, "Closest", uv_map="Tiles", **AMBIENT))
    select_only(plane)
    assert bake(target="IMAGE", model="PHONG", width=2 * W, height=H, margin=0, name="InMemory") == {"FINISHED"}
    got = baked_image("InMemory")
    np.testing.assert_allclose(got[:, :W], scenes.srgb_decode(scenes.pattern(W, H, 4)[..., :3]), atol=2e-6)
    np.testing.assert_allclose(got[:, W:], np.tile(scenes.srgb_decode([0.2, 0.4, 0.6]), (H, W, 1)), atol=2e-3)
    bpy.data.images["Tiles"].pack()
    scenes.reopen(tmp_path / "packed_udim.blend")
    select_only(bpy.data.objects["Plane"])
    assert bake(target="IMAGE", model="PHONG", width=2 * W, height=H, margin=0, name="Packed") == {"FINISHED"}
    np.testing.assert_allclose(baked_image("Packed"), got, atol=1e-6)


def test_a_missing_image_file_is_a_clear_error_and_writes_nothing(tmp_path):
    plane = scenes.uv_plane()
    img = scenes.image("Gone", scenes.pattern(W, H), "FILE", tmp_path)
    plane.data.materials.append(scenes.textured_material("Textured", img, **AMBIENT))
    scenes.reopen(tmp_path / "missing.blend")
    (tmp_path / "Gone.png").unlink()
    bpy.data.images["Gone"].reload()
    select_only(bpy.data.objects["Plane"])
    for target in ("VERTEX_COLORS", "IMAGE"):
        with pytest.raises(RuntimeError, match=r"The image 'Gone' \(Base Color of material 'Textured'\) reads .*Gone.png, which cannot be loaded"):
            bake(target=target, resolution=16)
    assert "Gouraud" not in bpy.data.objects["Plane"].data.color_attributes and "Gouraud" not in bpy.data.images


def test_a_node_between_the_texture_and_base_color_is_named_in_a_warning(capfd):
    plane = scenes.uv_plane()
    img = scenes.image("Albedo", scenes.pattern(W, H))
    mat = scenes.textured_material("Mixed", img, diffuse_color=(0.1, 0.2, 0.3), diffuse_source="BASE_COLOR", **AMBIENT)
    tree = mat.node_tree
    principled = tree.nodes["Principled BSDF"]
    hue = tree.nodes.new("ShaderNodeHueSaturation")
    hue.name = "Tint"
    tree.links.new(tree.nodes["Albedo"].outputs["Color"], hue.inputs["Color"])
    tree.links.new(hue.outputs["Color"], principled.inputs["Base Color"])
    plane.data.materials.append(mat)
    select_only(plane)
    assert bake() == {"FINISHED"}
    out = capfd.readouterr().out
    assert "The Base Color of material 'Mixed' comes from Hue/Saturation/Value 'Tint', which the add-on cannot read" in out
    assert "Od is its Custom colour (0.100, 0.200, 0.300) instead" in out
    np.testing.assert_allclose(colors(plane.data, "Gouraud")[:, :3], np.tile([0.1, 0.2, 0.3], (4, 1)), rtol=1e-6)


def test_a_uv_map_node_naming_a_map_the_mesh_lacks_is_an_error():
    plane = scenes.uv_plane()
    img = scenes.image("Albedo", scenes.pattern(W, H))
    plane.data.materials.append(scenes.textured_material("Textured", img, uv_map="Nowhere", **AMBIENT))
    select_only(plane)
    with pytest.raises(RuntimeError, match="reads the UV map 'Nowhere', which 'Plane' does not have"):
        bake()


def test_an_object_linked_material_slot_gives_the_objects_texture(tmp_path):
    plane = scenes.uv_plane()
    plane.data.materials.append(scenes.material("OnMesh", diffuse_color=(0.5, 0.5, 0.5), **AMBIENT))
    img = scenes.image("Albedo", scenes.pattern(W, H, 7), "PACKED")
    plane.material_slots[0].link = "OBJECT"
    plane.material_slots[0].material = scenes.textured_material("OnObject", img, "Closest", **AMBIENT)
    scenes.reopen(tmp_path / "linked.blend")
    select_only(bpy.data.objects["Plane"])
    assert bake(target="IMAGE", model="PHONG", width=W, height=H, margin=0) == {"FINISHED"}
    np.testing.assert_allclose(baked_image("Phong"), expected_od("Albedo"), atol=2e-6)


def test_the_preview_samples_the_texture_at_each_pixel(addon_module, tmp_path):
    import importlib

    plane = scenes.uv_plane()
    plane.data.materials.append(scenes.textured_material("Textured", scenes.image("Albedo", scenes.pattern(W, W, 2), "PACKED"),
                                                         "Closest", **AMBIENT))
    scenes.camera((0, 0, 5), ortho=True)
    bpy.context.scene.camera.data.ortho_scale = 2.0  # the plane exactly fills the view
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = 100
    scenes.reopen(tmp_path / "preview.blend")
    preview = importlib.import_module(addon_module.__name__ + ".addon.targets.preview")
    base = importlib.import_module(addon_module.__name__ + ".addon.targets.base")
    surface = importlib.import_module(addon_module.__name__ + ".addon.surface")
    options = preview.PreviewOptions(models=("FLAT", "PHONG", "FAST_PHONG"), resolution=W)
    tiles = base.finish(preview.render(surface.gather(bpy.context, [bpy.data.objects["Plane"]]), options)).tiles
    expected = expected_od("Albedo")  # W × W texels, one per pixel
    for model in ("PHONG", "FAST_PHONG"):
        np.testing.assert_allclose(tiles[model][..., :3], expected, atol=2e-6)
    assert np.ptp(tiles["FLAT"][..., :3].reshape(-1, 3), axis=0).max() == 0.0  # one face, one colour
    select_only(bpy.data.objects["Plane"])
    assert bpy.ops.shading_models.preview(models={"PHONG"}, resolution=W) == {"FINISHED"}


def test_from_principled_bsdf_sets_ks_n_and_os_by_the_documented_mapping():
    sphere = scenes.uv_sphere()
    mat = scenes.material("Shiny", specular_model="BLINN")
    if mat.node_tree is None:
        mat.use_nodes = True
    principled = mat.node_tree.nodes["Principled BSDF"]
    for name, value in {"Roughness": 0.45, "IOR": 1.45, "Specular IOR Level": 0.6, "Specular Tint": (1.0, 0.8, 0.5, 1.0)}.items():
        principled.inputs[name].default_value = value
    sphere.data.materials.append(mat)
    select_only(sphere)
    assert (mat.shading_models.ks, mat.shading_models.shininess) == (0.5, 32.0)  # the defaults stay as they are
    assert bpy.ops.shading_models.specular_from_principled() == {"FINISHED"}
    alpha = 0.45**2
    n = 2 / alpha**2 - 2  # Blinn-Phong for Beckmann's α (BLINN: (N·H)^n)
    f0 = ((1.45 - 1) / (1.45 + 1)) ** 2 * 2 * 0.6
    settings = mat.shading_models
    assert settings.shininess == pytest.approx(n, rel=1e-6)
    assert settings.ks == pytest.approx(f0 * (n + 8) / 8, rel=1e-6)
    assert tuple(settings.specular_color) == pytest.approx((1.0, 0.8, 0.5), rel=1e-6)
    settings.specular_model = "PHONG"
    assert bpy.ops.shading_models.specular_from_principled() == {"FINISHED"}
    assert settings.shininess == pytest.approx(n / 4, rel=1e-6)  # (R·V)^n: a quarter of N·H's exponent
    # No Principled BSDF behind the output: the button is greyed out.
    diffuse = mat.node_tree.nodes.new("ShaderNodeBsdfDiffuse")
    mat.node_tree.links.new(diffuse.outputs["BSDF"], mat.node_tree.nodes["Material Output"].inputs["Surface"])
    assert not bpy.ops.shading_models.specular_from_principled.poll()


def test_the_cycles_albedo_fallback_works_for_vertex_colours_and_leaves_the_scene_as_it_was(capfd):
    sphere = scenes.uv_sphere()
    mat = scenes.material("Mixed", **AMBIENT)
    if mat.node_tree is None:
        mat.use_nodes = True
    tree = mat.node_tree
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.inputs["Factor"].default_value = 0.25
    mix.inputs[6].default_value = (0.8, 0.2, 0.1, 1.0)  # A
    mix.inputs[7].default_value = (0.0, 0.4, 0.9, 1.0)  # B
    tree.links.new(mix.outputs[2], tree.nodes["Principled BSDF"].inputs["Base Color"])
    sphere.data.materials.append(mat)
    select_only(sphere)
    assert bake() == {"FINISHED"}
    assert "comes from Mix 'Mix', which the add-on cannot read" in capfd.readouterr().out
    mat.shading_models.diffuse_source = "CYCLES_ALBEDO"
    mat.shading_models.albedo_resolution = 64
    images, nodes = set(bpy.data.images.keys()), len(tree.nodes)
    assert bake() == {"FINISHED"}
    assert "cannot read" not in capfd.readouterr().out
    mixed = 0.75 * np.array([0.8, 0.2, 0.1]) + 0.25 * np.array([0.0, 0.4, 0.9])  # Mix's linear blend, by hand
    np.testing.assert_allclose(colors(sphere.data, "Gouraud")[:, :3], np.tile(mixed, (len(sphere.data.vertices), 1)), atol=1e-5)
    assert set(bpy.data.images.keys()) == images and len(tree.nodes) == nodes
    assert bpy.context.scene.render.engine != "CYCLES" and bpy.context.view_layer.objects.active == sphere


def test_a_texture_with_alpha_below_one_is_read_as_stored_with_a_warning(capfd):
    plane = scenes.uv_plane()
    pixels = scenes.pattern(W, H)
    pixels[0, 0, 3] = 0.5
    plane.data.materials.append(scenes.textured_material("Textured", scenes.image("Albedo", pixels), "Closest", **AMBIENT))
    select_only(plane)
    assert bake(target="IMAGE", model="PHONG", width=W, height=H, margin=0) == {"FINISHED"}
    assert "The image 'Albedo' (Base Color of material 'Textured') has texels with alpha down to 0.50" in capfd.readouterr().out
    np.testing.assert_allclose(baked_image("Phong"), expected_od("Albedo"), atol=2e-6)


def test_baking_into_the_texture_the_bake_reads_says_the_next_bake_reads_the_lit_result(capfd):
    """The image named for the bake is the Base Color texture it read Od from: the bake is
    right once, but it replaces the texture, so it says so; into another image, nothing."""
    plane = scenes.uv_plane(cuts=1)
    img = bpy.data.images.new("Albedo", W, H, alpha=True)
    img.generated_type = "COLOR_GRID"
    plane.data.materials.append(scenes.textured_material("Textured", img, "Linear", **AMBIENT))
    select_only(plane)
    warning = "'Albedo' is a texture this bake read Od from: it now holds the lit result"
    capfd.readouterr()
    assert bake(target="IMAGE", model="PHONG", name="Other", width=W, height=H, margin=0, float_image=False) == {"FINISHED"}
    assert warning not in capfd.readouterr().out
    assert bake(target="IMAGE", model="PHONG", name="Albedo", width=W, height=H, margin=0) == {"FINISHED"}
    assert warning in capfd.readouterr().out
    np.testing.assert_array_equal(scenes.image_pixels("Albedo"), scenes.image_pixels("Other"))  # right once


def test_a_16_bit_srgb_texture_is_interpolated_encoded_as_an_8_bit_one_is(tmp_path):
    """Cycles interpolates an sRGB image's encoded values, whatever its depth; Blender hands
    a 16-bit PNG's over decoded, and blending those gave 0.508 midway on a black and white
    checker where Cycles gives 0.221 (a stranger's pass: up to 0.287 off, for 16-bit PNG
    and TIFF and sRGB-tagged EXR alike). Now the same checker bakes alike at 8 and 16 bits."""
    checker = np.zeros((2, 2, 4), np.float32)
    checker[..., 3] = 1.0
    checker[0, 0, :3] = checker[1, 1, :3] = 1.0
    source = bpy.data.images.new("checker", 2, 2, alpha=True, float_buffer=True)
    source.pixels.foreach_set(checker.ravel())
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    settings = scene.render.image_settings
    paths = {}
    for depth in ("8", "16"):
        settings.file_format, settings.color_depth = "PNG", depth
        paths[depth] = str(tmp_path / f"checker{depth}.png")
        source.save_render(paths[depth], scene=scene)
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.object
    select_only(plane)
    baked = {}
    for label, depth, space in (("8", "8", "sRGB"), ("16", "16", "sRGB"), ("16 data", "16", "Non-Color")):
        image = bpy.data.images.load(paths[depth], check_existing=False)
        image.colorspace_settings.name = space
        assert image.is_float == (depth == "16")
        plane.data.materials.clear()
        plane.data.materials.append(scenes.textured_material(f"Checker {label}", image, "Linear", **AMBIENT))
        assert bake(model="PHONG", target="IMAGE", name=f"Bake {label}", terms={"AMBIENT"}, resolution=16,
                    margin=0) == {"FINISHED"}
        baked[label] = baked_image(f"Bake {label}")
    np.testing.assert_allclose(baked["16"], baked["8"], atol=1e-5)
    assert np.abs(baked["16 data"] - baked["16"]).max() > 0.2, "a Non-Color 16-bit image is blended linear"
