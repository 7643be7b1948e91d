"""glTF that carries the bake: Blender's exporter, with its defaults, puts it in COLOR_0.

End to end: bake with the preview material, ``bpy.ops.export_scene.gltf`` with nothing but
a file path and a format (.glb, and .gltf with its .bin), then read the file back with the
reader below (numpy over the accessors, not Blender's importer) and compare COLOR_0 with
the colour attribute at every corner of every triangle. Khronos' glTF-Validator (npm
``gltf-validator``, installed by ``make validator``, which ``make test`` runs) checks every
file: no errors, and no warnings.

What the exporter writes (io_scene_gltf2, blender/exp/primitive_extract.py,
``__manage_color_attributes``): the colour attribute the material reads, through its
``color`` (linear) values for FLOAT_COLOR and BYTE_COLOR alike; as FLOAT VEC3 when the
material uses no alpha (the preview's case), as normalised UNSIGNED_SHORT VEC4 (rounded
to nearest, clamped to [0, 1]) when it adds alpha. So the tolerance is the accessor's: 0
for FLOAT, half a step of 1/65535 or 1/255 for normalised integers.

Vertices are matched to Blender's by position: glTF is +Y up, Blender (x, y, z) is glTF
(x, z, −y), in the object's own space (the node carries the object's transform). Each
glTF triangle is matched to Blender's loop triangle of the same three vertices, so each
glTF vertex is compared with the exact face corner it stands for: the exporter splits a
vertex wherever its corners' colours (or normals, UVs) differ.
"""

from __future__ import annotations

import base64
import json
import shutil
import struct
import subprocess
from pathlib import Path

import bpy
import numpy as np
import pytest

import scenes
from fresh import in_fresh_process
from scenes import colors, select_only

REPO = Path(__file__).resolve().parents[2]
VALIDATOR_SCRIPT = REPO / "tools" / "node" / "validate.js"
VALIDATOR_PACKAGE = REPO / "tools" / "node" / "node_modules" / "gltf-validator" / "package.json"

COMPONENT_TYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
GLB_MAGIC, GLB_JSON, GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
TRIANGLES = 4
NEAREST = 9728

# Written for the spec's formula, not taken from the add-on's colour code.


def srgb_decoded(encoded):
    """IEC 61966-2-1's decoding: v/12.92 up to 0.04045, else ((v + 0.055)/1.055)^2.4."""
    v = np.asarray(encoded, np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


# --- a glTF reader: JSON + buffers, accessors as numpy arrays ------------------------------------


class Gltf:
    """A .gltf (JSON and external or data: buffers) or .glb (JSON and BIN chunks) file."""

    def __init__(self, path: Path):
        data = path.read_bytes()
        if path.suffix.lower() == ".glb":
            magic, version, length = struct.unpack_from("<III", data, 0)
            assert (magic, version, length) == (GLB_MAGIC, 2, len(data)), "a GLB 2 header with the file's length"
            chunks, offset = {}, 12
            while offset < length:
                size, kind = struct.unpack_from("<II", data, offset)
                chunks[kind] = data[offset + 8: offset + 8 + size]
                offset += 8 + size
            self.json = json.loads(chunks[GLB_JSON])
            self.buffers = [chunks[GLB_BIN] if "uri" not in b else self._load(path, b["uri"]) for b in self.json["buffers"]]
        else:
            self.json = json.loads(data)
            self.buffers = [self._load(path, b["uri"]) for b in self.json["buffers"]]
        for buffer, declared in zip(self.buffers, self.json["buffers"], strict=True):
            assert len(buffer) >= declared["byteLength"]

    @staticmethod
    def _load(path: Path, uri: str) -> bytes:
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        return (path.parent / uri).read_bytes()

    def accessor(self, index: int) -> tuple[np.ndarray, dict]:
        """(count, width) values, normalised integers divided by their maximum; and the accessor."""
        accessor = self.json["accessors"][index]
        assert "sparse" not in accessor, "the exporter writes no sparse accessors here"
        dtype = np.dtype(COMPONENT_TYPES[accessor["componentType"]]).newbyteorder("<")
        width, count = WIDTHS[accessor["type"]], accessor["count"]
        view = self.json["bufferViews"][accessor["bufferView"]]
        buffer = self.buffers[view["buffer"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        stride = view.get("byteStride", width * dtype.itemsize)
        assert start + (count - 1) * stride + width * dtype.itemsize <= view.get("byteOffset", 0) + view["byteLength"]
        values = np.ndarray((count, width), dtype, buffer, start, (stride, dtype.itemsize)).astype(np.float64)
        if accessor.get("normalized"):
            values /= np.iinfo(dtype).max
        return values, accessor

    def mesh_of(self, object_name: str) -> dict:
        (node,) = [n for n in self.json["nodes"] if n.get("name") == object_name]
        return self.json["meshes"][node["mesh"]]


def step_of(accessor: dict) -> float:
    """The accessor's quantisation: 0 for floats, 1/max for normalised integers."""
    dtype = COMPONENT_TYPES[accessor["componentType"]]
    return 0.0 if dtype is np.float32 else 1.0 / np.iinfo(dtype).max


def blender_positions(gltf_positions: np.ndarray) -> np.ndarray:
    """glTF (x, z, −y), +Y up, back to Blender's (x, y, z)."""
    x, y, z = gltf_positions.T
    return np.stack([x, -z, y], axis=1)


def corners_of_gltf_vertices(gltf: Gltf, primitive: dict, mesh) -> tuple[np.ndarray, np.ndarray, set]:
    """For each corner of each glTF triangle: (glTF vertex, Blender corner); and the loop
    triangles matched (as sets of Blender vertices)."""
    assert primitive.get("mode", TRIANGLES) == TRIANGLES
    positions, _ = gltf.accessor(primitive["attributes"]["POSITION"])
    indices, _ = gltf.accessor(primitive["indices"])
    indices = indices.astype(np.int64).reshape(-1, 3)

    coordinates = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", coordinates)
    by_position = {tuple(co): index for index, co in enumerate(coordinates.reshape(-1, 3).astype(np.float64))}
    assert len(by_position) == len(mesh.vertices), "the test meshes have no two vertices at one place"
    vertex = np.array([by_position[tuple(co)] for co in blender_positions(positions)])  # KeyError: a position moved

    mesh.calc_loop_triangles()
    triangles = {}
    for triangle in mesh.loop_triangles:
        triangles[frozenset(triangle.vertices)] = dict(zip(triangle.vertices, triangle.loops, strict=True))
    gltf_vertices, corners, seen = [], [], set()
    for triangle in indices:
        key = frozenset(vertex[triangle])
        loops = triangles[key]  # KeyError: a triangle Blender does not have
        seen.add(key)
        for index in triangle:
            gltf_vertices.append(index)
            corners.append(loops[vertex[index]])
    return np.array(gltf_vertices), np.array(corners), seen


def read_back(path: Path, obj, semantic: str = "COLOR_0", name: str | None = None) -> dict:
    """``semantic`` of ``obj``'s primitives against a colour attribute (the render colour
    unless ``name``), corner by corner. Normalised integers hold [0, 1] only: the attribute
    is compared clamped there (``in_range`` says whether it needed to be)."""
    gltf = Gltf(path)
    mesh = obj.data
    attribute = mesh.color_attributes[name if name else mesh.color_attributes.render_color_index]
    linear = colors(mesh, attribute.name)
    if attribute.domain == "POINT":
        at_corner = np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", at_corner)
        linear = linear[at_corner]
    found, expected, steps, seen, materials = [], [], set(), set(), set()
    for primitive in gltf.mesh_of(obj.name)["primitives"]:
        color, accessor = gltf.accessor(primitive["attributes"][semantic])
        steps.add(step_of(accessor))
        gltf_vertices, corners, matched = corners_of_gltf_vertices(gltf, primitive, mesh)
        seen |= matched
        found.append(color[gltf_vertices])
        expected.append(linear[corners][:, : color.shape[1]])
        materials.add(primitive.get("material"))
    assert seen == {frozenset(t.vertices) for t in mesh.loop_triangles}, "every triangle of the mesh is in the file"
    (step,) = steps
    found, expected = np.concatenate(found), np.concatenate(expected)
    in_range = bool(0.0 <= expected.min() and expected.max() <= 1.0)
    if step > 0:
        expected = np.clip(expected, 0.0, 1.0)
    return {"in_range": in_range, "gltf": gltf, "found": found, "expected": expected, "step": step,
            "materials": materials, "difference": float(np.abs(found - expected).max()), "attribute": attribute}


# --- Khronos' glTF-Validator ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def validate():
    """``validate(path)``: the validator's report of one file (a dict; see tools/node/validate.js)."""
    node = shutil.which("node")
    if node is None:
        pytest.fail("glTF-Validator: Node.js (`node`) is not on PATH; install it (Debian: nodejs npm)", pytrace=False)
    if not VALIDATOR_PACKAGE.exists():
        pytest.fail("glTF-Validator is not installed in tools/node: run `make validator` (`make test` does)",
                    pytrace=False)

    def run(path: Path) -> dict:
        done = subprocess.run([node, str(VALIDATOR_SCRIPT), str(path)], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        (report,) = json.loads(done.stdout)
        return report

    return run


def issues(report: dict, severity: int) -> list[str]:
    """Codes and pointers of the report's messages of one severity (0 error, 1 warning, 2 info, 3 hint)."""
    return [f"{m['code']} {m.get('pointer', '')}".strip() for m in report["issues"]["messages"] if m["severity"] == severity]


def assert_valid(report: dict) -> None:
    errors, warnings = issues(report, 0), issues(report, 1)
    print(f"glTF-Validator {report['validatorVersion']} on {report['uri']}: {report['issues']['numErrors']} errors, "
          f"{report['issues']['numWarnings']} warnings, {report['issues']['numInfos']} infos "
          f"{issues(report, 2)}, {report['issues']['numHints']} hints")
    assert not errors, errors
    assert not warnings, warnings


# --- the round trip ------------------------------------------------------------------------------

FORMATS = {"GLB": ".glb", "GLTF_SEPARATE": ".gltf"}


def export(path: Path, export_format: str) -> None:
    """The exporter with its defaults: only the file and the format chosen."""
    assert bpy.ops.export_scene.gltf(filepath=str(path), export_format=export_format) == {"FINISHED"}


def lit_scene(domain: str):
    """A smooth sphere (Gouraud: one colour per vertex, POINT) or a flat one (FLAT: one per
    face, CORNER), lit in colour so that R, G and B differ."""
    sphere = scenes.uv_sphere(segments=16, rings=8)
    sphere.rotation_euler = (0.4, 0.2, 0.9)  # the node carries it; positions stay in object space
    sphere.location = (0.5, -1.0, 0.25)
    sphere.data.materials.append(scenes.material("Own", ka=0.1, kd=0.7, ks=0.3, shininess=12,
                                                 diffuse_color=(0.9, 0.4, 0.15)))
    scenes.sun((0.3, -0.5, 1.0), color=(1.0, 0.9, 0.7))
    scenes.point_light((-2, -2, 1.5), color=(0.3, 0.5, 1.0), intensity=2.0)
    scenes.camera((0, -6, 2))
    select_only(sphere)
    model = {"POINT": "GOURAUD", "CORNER": "FLAT"}[domain]
    return sphere, model


@pytest.mark.parametrize("export_format", FORMATS)
@pytest.mark.parametrize("domain", ["POINT", "CORNER"])
@pytest.mark.parametrize("color_type", ["FLOAT_COLOR", "BYTE_COLOR"])
def test_the_bake_is_color_0_of_an_unlit_material_with_the_exporters_defaults(
        tmp_path, capfd, validate, color_type, domain, export_format):
    sphere, model = lit_scene(domain)
    assert bpy.ops.shading_models.bake(model=model, color_type=color_type, preview_material=True) == {"FINISHED"}
    attribute = sphere.data.color_attributes[model.title()]
    assert (attribute.domain, attribute.data_type) == (domain, color_type)
    capfd.readouterr()
    path = tmp_path / f"bake{FORMATS[export_format]}"
    export(path, export_format)
    log = capfd.readouterr().out
    assert "will not be exported" not in log

    back = read_back(path, sphere)
    print(f"{color_type} {domain} {export_format}: COLOR_0 {back['found'].shape[1]} components, step {back['step']:.3g}, "
          f"{len(back['found'])} triangle corners, max |COLOR_0 − bake| = {back['difference']:.3g}")
    assert back["in_range"], "a bake within [0, 1], glTF's range for COLOR_0 (see the test after this one)"
    assert back["found"].shape[1] == 3, "no alpha: the preview material uses none"
    assert back["difference"] <= back["step"] / 2
    assert np.ptp(back["expected"], axis=0).min() > 0.2, "R, G and B each vary over the sphere"

    # What an engine shows: KHR_materials_unlit, base colour 1 and no texture, so the colour is COLOR_0.
    gltf = back["gltf"]
    (material,) = [gltf.json["materials"][index] for index in back["materials"]]
    assert material["name"] == "Shading Models Preview"
    assert "KHR_materials_unlit" in material["extensions"] and "KHR_materials_unlit" in gltf.json["extensionsUsed"]
    pbr = material.get("pbrMetallicRoughness", {})
    assert pbr.get("baseColorFactor", [1, 1, 1, 1]) == [1, 1, 1, 1] and "baseColorTexture" not in pbr
    assert "emissiveFactor" not in material and "emissiveTexture" not in material
    assert_valid(validate(path))


def test_a_default_bake_brighter_than_white_exports_clamped_and_valid(tmp_path, validate, capfd, extension):
    """glTF requires COLOR_0 within [0, 1], and the exporter writes float colours as they
    are: a default bake (FLOAT_COLOR) above 1 in a highlight made a file the validator
    rejected (ACCESSOR_NON_CLAMPED, one error per value). The add-on's export hook clamps
    float vertex colours to [0, 1]: a shiny sphere baked with the preview material, saved,
    then exported in a fresh process with the exporter's defaults gives COLOR_0 equal to
    the bake clamped to [0, 1], and a file with 0 errors and 0 warnings. The bake said that
    values pass 1 and what the export does with them."""
    sphere = scenes.shiny_sphere()
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    said = capfd.readouterr().out
    bake = colors(sphere.data, "Gouraud")[:, :3]
    above = int((bake > 1.0).sum())
    assert bake.max() > 1.2 and above > 0
    assert f"{above:,} of {bake.size:,} values of 'Gouraud' are above 1" in said, said
    assert "a glTF export clamps them to 1" in said
    blend = tmp_path / "shiny.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    path = tmp_path / "shiny.glb"
    in_fresh_process(extension, blend, """
assert bpy.ops.export_scene.gltf(filepath=values["path"]) == {"FINISHED"}
result(None)
""", path=str(path))
    back = read_back(path, sphere)
    clamped = np.clip(back["expected"], 0.0, 1.0)
    difference = float(np.abs(back["found"] - clamped).max())
    print(f"FLOAT_COLOR above 1: bake max {back['expected'].max():.3f}, {above} values above 1, "
          f"max |COLOR_0 − clamp(bake, 0, 1)| = {difference:.3g}")
    assert back["step"] == 0.0 and difference == 0.0, "COLOR_0 is the bake clamped to [0, 1], bit for bit"
    assert_valid(validate(path))


def test_an_emission_node_preview_loses_color_0_and_baking_again_rebuilds_it(tmp_path, capfd):
    """Why the preview links the colour straight into the output: with an Emission node
    in between (the add-on's earlier preview), the exporter sees a lit material, warns,
    and writes a white placeholder as COLOR_0. Baking again rebuilds the preview."""
    sphere, model = lit_scene("POINT")
    assert bpy.ops.shading_models.bake(model=model, preview_material=True) == {"FINISHED"}
    tree = sphere.material_slots[0].material.node_tree
    (source,) = [n for n in tree.nodes if n.type == "VERTEX_COLOR"]
    (output,) = [n for n in tree.nodes if n.type == "OUTPUT_MATERIAL"]
    emission = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(source.outputs["Color"], emission.inputs["Color"])
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    path = tmp_path / "emission.glb"
    capfd.readouterr()
    export(path, "GLB")
    assert "The active Vertex Color will not be exported" in capfd.readouterr().out
    gltf = Gltf(path)
    (primitive,) = gltf.mesh_of(sphere.name)["primitives"]
    placeholder, accessor = gltf.accessor(primitive["attributes"]["COLOR_0"])
    assert accessor["componentType"] == 5121 and np.all(placeholder == 1.0), "white, UNSIGNED_BYTE"
    assert "KHR_materials_unlit" not in gltf.json["materials"][primitive["material"]].get("extensions", {})

    assert bpy.ops.shading_models.bake(model=model, preview_material=True) == {"FINISHED"}
    export(path, "GLB")
    assert "will not be exported" not in capfd.readouterr().out
    assert read_back(path, sphere)["difference"] == 0.0


def test_byte_colours_arrive_as_the_linear_decoding_of_their_stored_bytes(tmp_path):
    """BYTE_COLOR stores sRGB-encoded bytes; COLOR_0 holds their decoding (the spec's formula,
    to float32 rounding), which is what the attribute's ``color`` gives."""
    sphere, model = lit_scene("POINT")
    assert bpy.ops.shading_models.bake(model=model, color_type="BYTE_COLOR", preview_material=True) == {"FINISHED"}
    path = tmp_path / "bytes.glb"
    export(path, "GLB")
    back = read_back(path, sphere)
    corner_vertex = np.empty(len(sphere.data.loops), np.int32)
    sphere.data.loops.foreach_get("vertex_index", corner_vertex)
    stored = np.round(colors(sphere.data, back["attribute"].name, "color_srgb")[:, :3] * 255) / 255
    gltf = back["gltf"]
    primitive = gltf.mesh_of(sphere.name)["primitives"][0]
    gltf_vertices, corners, _ = corners_of_gltf_vertices(gltf, primitive, sphere.data)
    color, _ = gltf.accessor(primitive["attributes"]["COLOR_0"])
    difference = np.abs(color[gltf_vertices] - srgb_decoded(stored[corner_vertex[corners]])).max()
    print(f"BYTE_COLOR: max |COLOR_0 − decode(bytes)| = {difference:.3g}")
    assert difference <= 1e-6


def test_the_render_colour_is_color_0_and_other_bakes_follow(tmp_path, validate):
    """Several bakes on one mesh: COLOR_0 is the last one (the render colour the preview
    reads); the exporter's default "all vertex colours" adds the others as COLOR_1, …, as
    normalised UNSIGNED_SHORT RGBA, clamped to [0, 1]. ``export_all_vertex_colors=False``
    leaves them out."""
    sphere, _ = lit_scene("POINT")
    for model in ("FLAT", "GOURAUD"):
        assert bpy.ops.shading_models.bake(model=model, preview_material=True) == {"FINISHED"}
    path = tmp_path / "two.glb"
    export(path, "GLB")
    back = read_back(path, sphere)
    assert back["attribute"].name == "Gouraud" and back["difference"] == 0.0
    (primitive,) = back["gltf"].mesh_of(sphere.name)["primitives"]
    assert sorted(a for a in primitive["attributes"] if a.startswith("COLOR_")) == ["COLOR_0", "COLOR_1"]
    other = read_back(path, sphere, "COLOR_1", "Flat")
    print(f"COLOR_1 ('Flat', CORNER): {other['found'].shape[1]} components, step {other['step']:.3g}, "
          f"max |COLOR_1 − bake| = {other['difference']:.3g}")
    assert other["found"].shape[1] == 4 and other["step"] == 1 / 65535
    assert other["difference"] <= other["step"] / 2 + 1e-9
    assert_valid(validate(path))

    assert bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_all_vertex_colors=False) == {"FINISHED"}
    back = read_back(path, sphere)
    assert back["attribute"].name == "Gouraud" and back["difference"] == 0.0
    (primitive,) = back["gltf"].mesh_of(sphere.name)["primitives"]
    assert [a for a in primitive["attributes"] if a.startswith("COLOR_")] == ["COLOR_0"]
    assert_valid(validate(path))


def test_several_objects_and_material_slots_each_carry_their_own_bake(tmp_path, validate):
    """One preview material for every object and slot; each mesh's COLOR_0 is its own bake."""
    cube = scenes.cube(location=(-2, 0, 0))
    red = scenes.material("Red", ka=0.1, kd=0.6, ks=0.3, diffuse_color=(0.9, 0.1, 0.1))
    blue = scenes.material("Blue", ka=0.1, kd=0.5, ks=0.3, diffuse_color=(0.1, 0.2, 0.9))
    cube.data.materials.append(red)
    cube.data.materials.append(blue)
    cube.data.polygons[0].material_index = 1
    sphere = scenes.uv_sphere(location=(2, 0, 0))
    sphere.data.materials.append(blue)
    scenes.sun((0.3, -0.5, 1.0))
    scenes.camera((0, -8, 3))
    select_only(cube, sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    path = tmp_path / "scene.gltf"
    export(path, "GLTF_SEPARATE")
    for obj in (cube, sphere):
        back = read_back(path, obj)
        print(f"{obj.name}: {back['attribute'].domain}, max |COLOR_0 − bake| = {back['difference']:.3g}")
        assert back["in_range"] and back["difference"] == 0.0
    assert [m["name"] for m in back["gltf"].json["materials"]] == ["Shading Models Preview"]
    assert_valid(validate(path))


def test_an_image_bake_exports_as_an_unlit_base_colour_texture(tmp_path, validate):
    """The image preview is the same unlit material, its image the base colour texture,
    sampled nearest (Closest) through the baked UV map."""
    mesh = bpy.data.meshes.new("Quad")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
    quad = bpy.data.objects.new("Quad", mesh)
    bpy.context.scene.collection.objects.link(quad)
    mesh.materials.append(scenes.material("Own", ka=0.1, kd=0.8, ks=0.0))
    scenes.point_light((0.5, 0.2, 1.0))
    select_only(quad)
    assert bpy.ops.shading_models.bake(target="IMAGE", model="PHONG", resolution=16, preview_material=True) == {"FINISHED"}
    path = tmp_path / "image.glb"
    export(path, "GLB")
    gltf = Gltf(path)
    (primitive,) = gltf.mesh_of("Quad")["primitives"]
    material = gltf.json["materials"][primitive["material"]]
    assert material["name"] == "Shading Models Preview: Phong_Quad"
    assert "KHR_materials_unlit" in material["extensions"]
    texture = gltf.json["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
    sampler = gltf.json["samplers"][texture["sampler"]]
    assert sampler.get("magFilter") == NEAREST, "Closest: texels shown as baked"
    assert "TEXCOORD_0" in primitive["attributes"]
    assert_valid(validate(path))


def test_the_validator_reports_errors_in_a_broken_file(tmp_path, validate):
    """A control: the same file with COLOR_0 claiming more vertices than its buffer holds."""
    sphere, model = lit_scene("POINT")
    assert bpy.ops.shading_models.bake(model=model, preview_material=True) == {"FINISHED"}
    path = tmp_path / "good.gltf"
    export(path, "GLTF_SEPARATE")
    assert_valid(validate(path))
    document = json.loads(path.read_text())
    color = document["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"]
    document["accessors"][color]["count"] *= 4
    broken = tmp_path / "broken.gltf"
    broken.write_text(json.dumps(document))
    errors = issues(validate(broken), 0)
    print(f"the broken file: {errors}")
    assert any(f"/accessors/{color}" in error for error in errors), errors
