"""Cross-check against Cycles: its DIFFUSE/DIRECT bake under a sun of strength 1 is cosθ/π.

With ka = ks = 0, kd = 1 and white, the add-on's bakes must be π × Cycles' — at vertices
(colour attributes) and at texel centres (images), on smooth- and flat-shaded meshes, so
that both interpolated (PHONG) and face (FLAT) normals are compared with what Cycles does
with the same normals. With a textured Base Color, PHONG is π × Cycles' DIFFUSE
{DIRECT, COLOR}; and Od itself (ambient light only: ka = 1, kd = ks = 0, Ia = 1) equals
Cycles' DIFFUSE {COLOR} for every interpolation and extension, UDIM tiles, float and
Non-Color images. The figures are printed in the test report (docs/crosschecks.md).
"""

import math

import bpy
import numpy as np
import pytest

import scenes
from cycles_bake import cycles_image_bake, cycles_scene, report
from fresh import in_fresh_process
from scenes import select_only


def colours(mesh, name):
    attribute = mesh.color_attributes[name]
    buffer = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", buffer)
    return buffer.reshape(-1, 4)[:, 0]


def test_vertex_colours_equal_pi_times_cycles_on_a_smooth_sphere():
    sphere = scenes.uv_sphere(segments=40, rings=20)
    scenes.cycles_white(sphere)
    cycles_scene()
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD", normal_source="MESH") == {"FINISHED"}
    sphere.data.color_attributes.new("Cycles", "FLOAT_COLOR", "POINT")
    sphere.data.color_attributes.active_color = sphere.data.color_attributes["Cycles"]
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS") == {"FINISHED"}
    difference = np.abs(colours(sphere.data, "Gouraud") - math.pi * colours(sphere.data, "Cycles"))
    report("GOURAUD vertex colours vs pi x Cycles", difference)
    assert np.percentile(difference, 99) < 1e-4


@pytest.mark.parametrize("model", ["FLAT", "PHONG"])
def test_a_flat_shaded_mesh_bakes_its_face_normals_as_cycles_does(model):
    sphere = scenes.uv_sphere(segments=24, rings=12, smooth=False)
    scenes.cycles_white(sphere)
    cycles_scene()
    select_only(sphere)
    size = 128
    # FLAT lights each face once with its normal; PHONG with the mesh's (flat) normals.
    normals = "MESH" if model == "PHONG" else "FACE_AVERAGE"
    assert bpy.ops.shading_models.bake(model=model, target="IMAGE", normal_source=normals, resolution=size, margin=0) == {"FINISHED"}
    ours = np.empty(size * size * 4, np.float32)
    bpy.data.images[f"{model.title()}_Sphere"].pixels.foreach_get(ours)
    target = bpy.data.images.new("Cycles", size, size, float_buffer=True)
    material = sphere.data.materials[0]
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = target
    material.node_tree.nodes.active = node
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES") == {"FINISHED"}
    theirs = np.empty(size * size * 4, np.float32)
    target.pixels.foreach_get(theirs)
    ours, theirs = ours.reshape(-1, 4), theirs.reshape(-1, 4)
    both = (ours[:, 3] == 1) & (theirs[:, 3] == 1)
    difference = np.abs(ours[both, 0] - math.pi * theirs[both, 0])
    report(f"{model} image of a flat-shaded sphere vs pi x Cycles", difference)
    assert both.mean() > 0.9 and np.median(difference) < 1e-4 and np.percentile(difference, 99) < 1e-3


# --- textured Base Color (facts.md: Cycles' DIFFUSE/COLOR pass is the Base Color when the
# Principled BSDF's Specular IOR Level is 0) ---------------------------------------------------


def baked(model_label: str):
    """The one image a bake without a name made: '<Model>_<object>'."""
    [image] = [i for i in bpy.data.images if i.name.startswith(model_label + "_")]
    return image


def ours_image(name):
    image = baked(name)
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(-1, 4)


def test_a_textured_base_color_baked_by_phong_is_pi_times_cycles_diffuse_direct_and_colour():
    sphere = scenes.uv_sphere(segments=40, rings=20)
    texture = scenes.image("Albedo", scenes.pattern(48, 24, seed=9), "PACKED")
    sphere.data.materials.append(scenes.textured_material("Textured", texture, "Linear", ka=0.0, kd=1.0, ks=0.0))
    cycles_scene()
    select_only(sphere)
    size = 128
    assert bpy.ops.shading_models.bake(
        model="PHONG", target="IMAGE", normal_source="MESH", resolution=size, margin=0
    ) == {"FINISHED"}
    ours = ours_image("Phong")
    theirs = cycles_image_bake(sphere, size, {"DIRECT", "COLOR"})
    both = (ours[:, 3] == 1) & (theirs[:, 3] == 1)
    difference = np.abs(ours[both, :3] - math.pi * theirs[both, :3])
    lit = ours[both, :3].max(axis=1) > 0.0
    report("PHONG of a textured Base Color (8-bit sRGB, Linear) vs pi x Cycles DIFFUSE {DIRECT, COLOR}", difference.ravel())
    report("  the same over the lit texels only", difference[lit].ravel())
    assert both.mean() > 0.9 and lit.mean() > 0.3
    assert np.median(difference[lit]) < 2e-4 and np.percentile(difference, 99) < 1e-3 and difference.max() < 2e-3
    assert np.ptp(ours[both, :3], axis=0).max() > 0.3  # the texture shows


def sampling_scene(texture, interpolation, extension, texture_uv, cuts=1):
    """A plane whose texture UV map is ``texture_uv`` of its bake UVs, ambient light only
    (so each texel of our bake is Od), and Cycles set up for a COLOR-pass bake."""
    plane = scenes.uv_plane(cuts=cuts, uv_maps={"Tex": texture_uv})
    plane.data.materials.append(
        scenes.textured_material("Textured", texture, interpolation, extension, uv_map="Tex", ka=1.0, kd=0.0, ks=0.0)
    )
    cycles_scene()
    select_only(plane)
    return plane


# Texture UVs an affine map of the bake's, off the texel grid, spanning three periods in u
# and more than two in v, so every border and its neighbours are crossed.
def skewed(uv):
    return uv @ np.array([[3.1, 0.37], [-0.23, 2.71]]).T + (-1.13, -0.87)


@pytest.mark.parametrize("interpolation", ["Closest", "Linear", "Cubic", "Smart"])
@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_textures_are_sampled_as_cycles_samples_them(interpolation, extension):
    rng = np.random.default_rng(5)
    pixels = np.ones((3, 5, 4), np.float32)  # odd sizes, every texel random
    pixels[..., :3] = np.round(rng.uniform(0, 1, (3, 5, 3)) * 255) / 255
    plane = sampling_scene(scenes.image("Random", pixels, "PACKED"), interpolation, extension, skewed)
    size = 64
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=size, margin=0) == {"FINISHED"}
    ours = ours_image("Phong")[:, :3]
    theirs = cycles_image_bake(plane, size, {"COLOR"})[:, :3]
    compare(ours, theirs, interpolation, skewed(texel_centres(size)) * (5, 3),
            f"Od of an 8-bit sRGB texture, {interpolation}/{extension}, vs Cycles' DIFFUSE COLOR")


def texel_centres(size):
    """(size², 2) UVs of the texel centres of a size × size bake, rows from the bottom."""
    i, j = np.meshgrid(np.arange(size), np.arange(size))
    return np.stack([(i + 0.5) / size, (j + 0.5) / size], -1).reshape(-1, 2)


# Closest takes the texel a UV lies in; within this many texels of a texel's edge Cycles'
# bake may fall on either side (its sample positions are off texel centres by up to about
# 2e-4 texels of the texture here, measured), so those samples are counted, not compared.
EDGE = 1e-3


def compare(ours, theirs, interpolation, texture_texels, what):
    """Report ours vs Cycles and hold them to the measured figures; ``texture_texels``: each
    sample's position in texels of the texture (for Closest's ambiguous edge samples)."""
    difference = np.abs(ours - theirs)
    if interpolation == "Closest":
        on_edge = np.abs(texture_texels - np.round(texture_texels)).min(axis=1) < EDGE
        what += f" ({on_edge.sum()} samples within {EDGE} texel of an edge left out)"
        assert on_edge.mean() < 0.01
        difference = difference[~on_edge]
    difference = difference.ravel()
    report(what, difference)
    assert np.median(difference) < 2e-4 and np.percentile(difference, 99) < 1e-3 and difference.max() < 2e-3


@pytest.mark.parametrize("interpolation", ["Closest", "Linear"])
def test_udim_tiles_are_chosen_as_cycles_chooses_them(interpolation, tmp_path):
    for number, seed in ((1001, 1), (1002, 2), (1011, 3)):
        bpy.data.images.remove(scenes.image(f"albedo.{number}", scenes.pattern(4, 3, seed), "FILE", tmp_path))
    tiled = bpy.data.images.load(str(tmp_path / "albedo.1001.png"))
    tiled.source = "TILED"
    # u in [-0.5, 2.5), v in [-0.5, 1.5): negative UVs (truncated to tiles 1001, 1011), the three
    # tiles, and the missing 1003, 1012 and 1013. Cycles loads only tiles that hold a UV
    # vertex, so the plane is cut finely enough to put vertices in each.
    def tiles_uv(uv):
        return uv @ np.array([[3.01, 0.013], [-0.011, 2.03]]).T + (-0.507, -0.5037)

    plane = sampling_scene(tiled, interpolation, "REPEAT", tiles_uv, cuts=12)
    size = 96
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=size, margin=0) == {"FINISHED"}
    ours = ours_image("Phong")[:, :3]
    theirs = cycles_image_bake(plane, size, {"COLOR"})[:, :3]
    magenta = np.all(theirs == (1.0, 0.0, 1.0), axis=1)
    assert magenta.mean() > 0.1 and np.array_equal(magenta, np.all(ours == (1.0, 0.0, 1.0), axis=1))
    compare(ours, theirs, interpolation, tiles_uv(texel_centres(size)) * (4, 3),
            f"Od of a 3-tile UDIM texture, {interpolation}, vs Cycles ({magenta.sum()} magenta texels)")


@pytest.mark.parametrize("kind", ["float", "Non-Color"])
def test_float_and_non_colour_textures_are_read_as_cycles_reads_them(kind, tmp_path):
    pixels = scenes.pattern(6, 4, seed=8)
    if kind == "float":
        pixels[..., :3] *= 1.7  # colours above 1; alpha stays 1 (Cycles weighs colours by alpha)
        texture = scenes.image("Values", pixels, "PACKED", float_buffer=True)
    else:
        texture = scenes.image("Values", pixels, "FILE", tmp_path, colour_space="Non-Color")
    plane = sampling_scene(texture, "Linear", "REPEAT", skewed)
    size = 64
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=size, margin=0) == {"FINISHED"}
    ours = ours_image("Phong")[:, :3]
    theirs = cycles_image_bake(plane, size, {"COLOR"})[:, :3]
    compare(ours, theirs, "Linear", None, f"Od of a {kind} texture (Linear, REPEAT) vs Cycles")


def test_the_cycles_albedo_fallback_reads_any_node_tree_as_cycles_renders_its_colour():
    texture = scenes.image("Albedo", scenes.pattern(16, 16, seed=4), "PACKED")
    plane = sampling_scene(texture, "Linear", "REPEAT", skewed)
    material = plane.data.materials[0]
    tree = material.node_tree
    principled = tree.nodes["Principled BSDF"]
    principled.inputs["Specular IOR Level"].default_value = 0.5  # the fallback takes the specular layer out itself
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type, mix.name = "RGBA", "MULTIPLY", "Tint"
    mix.inputs["Factor"].default_value = 0.8
    mix.inputs[7].default_value = (0.9, 0.5, 0.2, 1.0)  # B
    tree.links.new(tree.nodes["Albedo"].outputs["Color"], mix.inputs[6])  # A
    tree.links.new(mix.outputs[2], principled.inputs["Base Color"])  # Result (colour)
    material.shading_models.diffuse_source = "CYCLES_ALBEDO"
    size = 64
    material.shading_models.albedo_resolution = size
    engine, nodes = bpy.context.scene.render.engine, len(tree.nodes)
    bake_settings = bpy.context.scene.render.bake
    bake_settings.margin, bake_settings.use_clear = 3, False
    bpy.context.scene.render.engine = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE"
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=size, margin=0) == {"FINISHED"}
    # Everything the albedo bake changed is back.
    assert bpy.context.scene.render.engine != "CYCLES" and len(tree.nodes) == nodes
    assert principled.inputs["Specular IOR Level"].default_value == 0.5
    assert "Shading Models albedo (temporary)" not in bpy.data.images
    assert [o.name for o in bpy.context.selected_objects] == ["Plane"]
    assert (bake_settings.margin, bake_settings.use_clear) == (3, False)
    bpy.context.scene.render.engine = engine
    ours = ours_image("Phong")[:, :3]
    principled.inputs["Specular IOR Level"].default_value = 0.0
    theirs = cycles_image_bake(plane, size, {"COLOR"})[:, :3]
    compare(ours, theirs, "Linear", None, "Od from the Cycles albedo fallback (a Mix node) vs Cycles' DIFFUSE COLOR")
    assert np.ptp(ours, axis=0).max() > 0.2


# --- artists' files in a fresh process --------------------------------------------------------

# In a fresh process on the saved file: the add-on's PHONG image bake of 'Plane' (its report
# too) and Cycles' DIFFUSE bake with ``values["passes"]`` into a float image, through UVMap.
OURS = """
import io, contextlib, math
plane = bpy.data.objects["Plane"]
select_only(plane)
size = values["size"]
log = io.StringIO()
with contextlib.redirect_stdout(log):
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=size, margin=0, name="Ours") == {"FINISHED"}
ours = np.empty(size * size * 4, np.float32)
bpy.data.images["Ours"].pixels.foreach_get(ours)
"""
CYCLES = """
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device, scene.cycles.samples = "CPU", 1
target = bpy.data.images.new("Cycles", size, size, float_buffer=True)
for material in plane.data.materials:
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = target
    material.node_tree.nodes.active = node
assert bpy.ops.object.bake(type="DIFFUSE", pass_filter=set(values["passes"]), target="IMAGE_TEXTURES", margin=0,
                           uv_layer="UVMap") == {"FINISHED"}
theirs = np.empty(size * size * 4, np.float32)
target.pixels.foreach_get(theirs)
"""
OURS_AND_CYCLES = OURS + CYCLES + """
result({"ours": ours.reshape(-1, 4)[:, :3].tolist(), "theirs": theirs.reshape(-1, 4)[:, :3].tolist(), "log": log.getvalue()})
"""


def saturated(seed=3) -> np.ndarray:
    """(4, 6, 4) float texels: the primaries and secondaries at full strength, then random
    colours: far outside Rec.709 once read as a wider gamut."""
    pixels = np.ones((4, 6, 4), np.float32)
    pixels[..., :3] = np.random.default_rng(seed).uniform(0, 1, (4, 6, 3))
    pixels[0, :, :3] = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]]
    return pixels


@pytest.mark.parametrize("space", ["ACEScg", "Linear Rec.2020", "Display P3"])
def test_a_wide_gamut_texture_gives_od_clamped_at_zero_as_cycles_does(space, tmp_path, extension):
    """A float EXR texture in a gamut wider than Rec.709 comes out of Blender's colour
    management with negative components; Cycles takes them as 0 (after interpolating).
    A saved file, baked in a fresh process: Od equals Cycles' DIFFUSE COLOR bake, and the
    bake says how much was clamped (before: up to 0.62 below Cycles, silently)."""
    texture = scenes.image("Wide", saturated(), "FILE", tmp_path, float_buffer=True, colour_space=space)
    sampling_scene(texture, "Linear", "REPEAT", skewed)
    texels = np.empty(len(texture.pixels), np.float32)
    texture.pixels.foreach_get(texels)
    assert texels.min() < -0.1, f"{space} reaches outside Rec.709"
    path = tmp_path / "wide.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    got = in_fresh_process(extension, path, OURS_AND_CYCLES, size=64, passes=["COLOR"])
    ours, theirs = np.array(got["ours"]), np.array(got["theirs"])
    assert theirs.min() >= 0.0
    compare(ours, theirs, "Linear", None, f"Od of a float {space} texture (Linear, REPEAT) vs Cycles")
    assert f"colour space '{space}') has" in got["log"] and "Od is clamped at 0 there, as Cycles does" in got["log"]


def skin_group():
    """A node group as shading artists make them: 'Skin Shader', its Principled BSDF's Base
    Color from the group's input, its Specular IOR Level 0.5 (the default) inside."""
    group = bpy.data.node_groups.new("Skin Shader", "ShaderNodeTree")
    group.interface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    group.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    inputs, outputs = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    principled = group.nodes.new("ShaderNodeBsdfPrincipled")
    principled.inputs["Specular IOR Level"].default_value = 0.5
    group.links.new(inputs.outputs["Albedo"], principled.inputs["Base Color"])
    group.links.new(principled.outputs["BSDF"], outputs.inputs["Shader"])
    return group


# In a fresh process: the add-on's Od (ambient only) of 'Plane', whose materials take the
# Cycles Albedo fallback, and every Specular IOR Level (its value, its links' mute state)
# before and after; then, as the reference, every level set to 0 by hand (links into it
# removed, in groups too) and Cycles' DIFFUSE COLOR bake.
LEVELS = """
def levels():
    trees = [(m.name, m.node_tree) for m in bpy.data.materials if m.node_tree] + [(g.name, g) for g in bpy.data.node_groups]
    return [[name, node.name, node.inputs["Specular IOR Level"].default_value,
             [link.is_muted for link in node.inputs["Specular IOR Level"].links]]
            for name, tree in trees for node in tree.nodes if node.type == "BSDF_PRINCIPLED"]
"""
ALBEDO_AGAINST_CYCLES = LEVELS + "before = levels()\n" + OURS + "after = levels()\n" + """
for tree in [m.node_tree for m in plane.data.materials] + list(bpy.data.node_groups):
    for node in tree.nodes:
        if node.type == "BSDF_PRINCIPLED":
            socket = node.inputs["Specular IOR Level"]
            for link in list(socket.links):
                tree.links.remove(link)
            socket.default_value = 0.0
""" + CYCLES + """
result({"ours": ours.reshape(-1, 4)[:, :3].tolist(), "theirs": theirs.reshape(-1, 4)[:, :3].tolist(),
        "before": before, "after": after})
"""


def test_the_albedo_fallback_takes_the_specular_layer_out_inside_node_groups_and_when_linked(tmp_path, extension):
    """The Cycles Albedo fallback bakes Od without the Principled BSDF's specular layer. An
    artist's materials hide the BSDF in a node group, or drive its Specular IOR Level from
    a Value node: the fallback sets every level to 0 there too (groups, nested, and links
    muted for the bake), so Od equals Cycles' colour pass without the layer (before: 2–3 %
    dark), and the file's nodes, groups and links are as they were afterwards."""
    texture = scenes.image("Albedo", scenes.pattern(16, 16, seed=4), "PACKED")
    plane = scenes.uv_plane(cuts=2)
    grouped = scenes.textured_material("Grouped", texture, ka=1.0, kd=0.0, ks=0.0)
    tree = grouped.node_tree
    principled = tree.nodes["Principled BSDF"]
    wrapper = bpy.data.node_groups.new("Character Skin", "ShaderNodeTree")  # the skin group, nested in another
    wrapper.interface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    wrapper.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    inner = wrapper.nodes.new("ShaderNodeGroup")
    inner.node_tree = skin_group()
    wrapper.links.new(wrapper.nodes.new("NodeGroupInput").outputs["Albedo"], inner.inputs["Albedo"])
    wrapper.links.new(inner.outputs["Shader"], wrapper.nodes.new("NodeGroupOutput").inputs["Shader"])
    outer = tree.nodes.new("ShaderNodeGroup")
    outer.node_tree = wrapper
    tree.links.new(tree.nodes["Albedo"].outputs["Color"], outer.inputs["Albedo"])
    tree.links.new(outer.outputs["Shader"], tree.get_output_node("CYCLES").inputs["Surface"])
    tree.nodes.remove(principled)
    driven = scenes.textured_material("Driven", texture, ka=1.0, kd=0.0, ks=0.0)
    level = driven.node_tree.nodes.new("ShaderNodeValue")
    level.outputs[0].default_value = 0.5
    driven.node_tree.links.new(level.outputs[0], driven.node_tree.nodes["Principled BSDF"].inputs["Specular IOR Level"])
    for material in (grouped, driven):
        material.shading_models.diffuse_source = "CYCLES_ALBEDO"
        material.shading_models.albedo_resolution = 64
        plane.data.materials.append(material)
    halves = np.arange(len(plane.data.polygons)) % 2
    plane.data.polygons.foreach_set("material_index", halves.astype(np.int32))
    cycles_scene()
    path = tmp_path / "skin.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    got = in_fresh_process(extension, path, ALBEDO_AGAINST_CYCLES, size=64, passes=["COLOR"])
    ours, theirs = np.array(got["ours"]), np.array(got["theirs"])
    compare(ours, theirs, "Linear", None, "Od from the Cycles albedo fallback (a nested node group; a driven "
            "Specular IOR Level) vs Cycles' DIFFUSE COLOR without the specular layer")
    assert np.ptp(ours, axis=0).max() > 0.2
    assert got["after"] == got["before"], "every Specular IOR Level and its link are as they were"
    assert sorted(got["before"]) == [["Driven", "Principled BSDF", 0.0, [False]], ["Skin Shader", "Principled BSDF", 0.5, []]]


def test_the_cycles_albedo_fallback_says_when_the_uv_map_overlaps(capfd):
    """Baked through the UV map, the albedo holds one colour where islands overlap: a cube
    after UV → Reset (every face the whole square) read the last face's colour on every
    face, unsaid (a stranger's pass). The bake says so; a cube whose islands do not
    overlap says nothing of it."""
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.object
    material = scenes.material("Albedo", ka=1.0, kd=0.0, ks=0.0)
    material.shading_models.diffuse_source = "CYCLES_ALBEDO"
    material.shading_models.albedo_resolution = 64
    if material.node_tree is None:
        material.use_nodes = True
    cube.data.materials.append(material)
    scenes.sun()
    scenes.camera()
    select_only(cube)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="FLAT", terms={"AMBIENT"}) == {"FINISHED"}
    assert "more than once (overlapping or stacked islands)" not in capfd.readouterr().out, "the cube's own UVs"
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.reset()
    bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.ops.shading_models.bake(model="FLAT", terms={"AMBIENT"}) == {"FINISHED"}
    out = capfd.readouterr().out
    assert "'Cube': its UV map 'UVMap' covers" in out and "more than once (overlapping or stacked islands)" in out
