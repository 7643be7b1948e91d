"""Where a material's ``Od`` comes from, read from its node tree; and textures' pixels in.

docs/theory.md, "Textured Od". ``Material.shading_models.diffuse_source``:

- ``BASE_COLOR`` (default): the Base Color of the material's Principled BSDF (the one
  the active Material Output's Surface is linked to; without such a link, the tree's
  first Principled BSDF); the material's viewport colour when it has no node tree. An
  unlinked Base Color is its value; one linked from an Image Texture's Color (through
  reroutes) is that texture, read through the UV map its Vector input names: a UV Map
  node's map, a Texture Coordinate node's UV or nothing (the mesh's active render UV
  map). Anything else (Mix, Hue/Saturation, a node group, a Mapping node on the vector…)
  cannot be read here: it is reported by name and ``Od`` is the Custom colour.
- ``CUSTOM``: the panel's ``diffuse_color``.
- ``CYCLES_ALBEDO``: Cycles bakes the material's albedo into a temporary image (see
  ``albedo.py``), so any node tree works.

:func:`read_texture` reads an image's pixels once (``foreach_get``; UDIM tiles from their
packed bytes, their files, or a copy saved from memory) into the core's ``Texture``.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import bpy
import numpy as np

from ..errors import BakeError
from ..shading.color import srgb_decode
from ..shading.materials import rows_in_use
from ..shading.raster import UVRaster
from ..shading.texture import SurfaceTextures, Texture, missing_tiles
from . import albedo, files
from .images import corner_uvs as corner_uvs_of
from .images import rgb_pixels, triangles, write_packed_tiles

DIFFUSE_SOURCES = ("BASE_COLOR", "CUSTOM", "CYCLES_ALBEDO")
# 8-bit images Blender hands over as stored: sRGB-encoded (decoded after interpolation,
# as Cycles does), or linear values as they are. Float images it hands over linear; those
# of colour space sRGB are encoded again to be sampled as Cycles samples them
# (:func:`sampled_encoded`).
SRGB = "sRGB"
DECODE_SLACK = 1e-4  # how far past 0–1 Blender's decoding of an sRGB float image may round
LINEAR_SPACES = ("Linear Rec.709", "Non-Color")
ACTIVE_RENDER = ""  # a texture's uv_map: the mesh's active render UV map


@dataclass(frozen=True)
class DiffuseSource:
    """What a material's ``Od`` is, as the panel shows it and the bake reads it.

    ``kind``: ``CUSTOM``, ``VALUE`` (the Base Color's value), ``VIEWPORT`` (no node tree:
    the viewport colour), ``TEXTURE``, ``UNREADABLE`` or ``CYCLES_ALBEDO``. ``color`` is
    ``Od`` wherever it is one colour (for ``UNREADABLE``, the Custom colour used instead).
    ``text`` says what is read, ``problem`` (``UNREADABLE``) why it cannot be, by node name.
    """

    kind: str
    color: tuple[float, float, float]
    text: str
    node: object = None  # TEXTURE: the Image Texture node
    uv_node: str = ""  # TEXTURE: the node that names its UV map, for messages
    uv_map: str = ACTIVE_RENDER  # TEXTURE: the UV map it reads
    problem: str = ""

    @property
    def textured(self) -> bool:
        return self.kind == "TEXTURE"


def _rgb(values) -> tuple[float, float, float]:
    return tuple(float(c) for c in tuple(values)[:3])


def node_label(node) -> str:
    """``Mix 'Mix.001'``: a node's kind and name, as messages name nodes."""
    return f"{node.bl_label or node.bl_idname} '{node.name}'"


def input_link(socket):
    """The link into ``socket``, looking through reroutes; None if unlinked or muted."""
    seen = 0
    while socket.is_linked and seen < 64:
        link = socket.links[0]
        if link.is_muted:
            return None
        if link.from_node.type != "REROUTE":
            return link
        socket = link.from_node.inputs[0]
        seen += 1
    return None


def principled_bsdf(material):
    """(the material's Principled BSDF or None, why not). See the module's docstring."""
    tree = material.node_tree if material is not None else None
    if tree is None:
        return None, "it has no node tree"
    output = tree.get_output_node("CYCLES")
    if output is not None:
        link = input_link(output.inputs["Surface"])
        if link is not None:
            node = link.from_node
            if node.type == "BSDF_PRINCIPLED" and node.mute:
                return None, f"its {node_label(node)} is muted, which Cycles renders black (no surface): unmute it " \
                             "(Shader Editor: select it, M)"
            if node.type == "BSDF_PRINCIPLED":
                return node, ""
            return None, f"its Surface is {node_label(node)}, not a Principled BSDF"
    for node in tree.nodes:
        if node.type == "BSDF_PRINCIPLED" and not node.mute:
            return node, ""
    return None, "it has no Principled BSDF"


def uses_nodes(material) -> bool:
    """True when the material renders through its node tree (Blender 4.5's ``use_nodes``;
    5.x always does, and deprecates the flag)."""
    if material.node_tree is None:
        return False
    if bpy.app.version >= (5, 0, 0):
        return True
    return bool(material.use_nodes)


def diffuse_source(material, mesh=None) -> DiffuseSource:
    """Where ``material``'s ``Od`` comes from (``material`` may be None: the default);
    ``mesh`` names the active render UV map in the text, where a texture reads it."""
    if material is None:
        return DiffuseSource("VALUE", (0.8, 0.8, 0.8), "No material: the default colour")
    settings = material.shading_models
    custom = _rgb(settings.diffuse_color)
    source = settings.diffuse_source
    if source == "CUSTOM":
        return DiffuseSource("CUSTOM", custom, "The Custom colour")
    if source == "CYCLES_ALBEDO":
        return DiffuseSource("CYCLES_ALBEDO", custom, "Cycles' albedo bake of the whole node tree")
    if not uses_nodes(material):
        return DiffuseSource("VIEWPORT", _rgb(material.diffuse_color), "The viewport colour (the material has no nodes)")
    bsdf, why = principled_bsdf(material)
    if bsdf is None:
        return _unreadable(custom, f"Material '{material.name}' has no Base Color to read: {why}")
    socket = bsdf.inputs["Base Color"]
    link = input_link(socket)
    if link is None:
        return DiffuseSource("VALUE", _rgb(socket.default_value), f"The Base Color value of '{bsdf.name}'")
    node = link.from_node
    where = f"Base Color of material '{material.name}'"
    if node.type != "TEX_IMAGE":
        return _unreadable(custom, f"The {where} comes from {node_label(node)}, which the add-on cannot read")
    problem = _texture_problem(node, link)
    if problem:
        return _unreadable(custom, f"The {where} comes from {node_label(node)}, {problem}")
    uv_node, uv_map, problem = _uv_map(node)
    if problem:
        return _unreadable(custom, f"The {where} comes from {node_label(node)}, whose Vector input {problem}")
    through = uv_map or _active_render_uv(mesh) or "the active render UV map"
    return DiffuseSource(
        "TEXTURE", custom, f"Image Texture '{node.image.name}' through {through}", node, uv_node, uv_map,
    )


def _active_render_uv(mesh) -> str:
    layers = getattr(mesh, "uv_layers", None) or ()
    return next((layer.name for layer in layers if layer.active_render), "")


def _unreadable(custom, problem: str) -> DiffuseSource:
    return DiffuseSource("UNREADABLE", custom, problem, problem=problem)


def _texture_problem(node, link) -> str:
    """Why an Image Texture node cannot be read as ``Od`` (empty when it can)."""
    if node.mute:
        return "which is muted"
    if link.from_socket.identifier != "Color":
        return f"its {link.from_socket.name} output, not its Color"
    image = node.image
    if image is None:
        return "which has no image (Cycles renders it magenta)"
    if image.source not in ("FILE", "GENERATED", "TILED"):
        return f"whose image '{image.name}' is a {image.source.lower()}, not a still image"
    if node.projection != "FLAT":
        return f"which uses {node.projection.title()} projection (only Flat is read)"
    space = image.colorspace_settings.name
    if not image.is_float and space != SRGB and space not in LINEAR_SPACES and not image.colorspace_settings.is_data:
        return f"whose 8-bit image '{image.name}' is in colour space '{space}' (read: sRGB, {', '.join(LINEAR_SPACES)})"
    return ""


def _uv_map(node) -> tuple[str, str, str]:
    """(the node naming the UV map, the map (empty: active render), problem) of an Image Texture."""
    link = input_link(node.inputs["Vector"])
    if link is None:
        return "", ACTIVE_RENDER, ""
    source = link.from_node
    if source.type == "UVMAP" and not source.mute:
        if getattr(source, "from_instancer", False):
            return "", "", f"comes from {node_label(source)} reading the instancer's UVs"
        return node_label(source), source.uv_map, ""
    if source.type == "TEX_COORD" and link.from_socket.identifier == "UV" and not source.mute:
        if getattr(source, "from_instancer", False):
            return "", "", f"comes from {node_label(source)} reading the instancer's UVs"
        return node_label(source), ACTIVE_RENDER, ""
    return "", "", f"comes from {node_label(source)}, not a UV map"


# --- pixels --------------------------------------------------------------------------------


def read_texture(source: DiffuseSource, material_name: str, cache: dict | None = None) -> tuple[Texture, float, float]:
    """The core's texture for a ``TEXTURE`` source: the image's pixels (read once per bake
    when ``cache`` is given) with the node's interpolation and extension; the image's
    smallest alpha (alpha is not read: Cycles renders texels with alpha below 1 darker);
    and the share of its colour values below 0 (a wide-gamut image converted to Blender's
    Rec.709 working space: ACEScg, Rec.2020, Display P3 …), which the core clamps at 0
    after sampling, as Cycles does)."""
    node = source.node
    image = node.image
    cache = {} if cache is None else cache
    key = image.name_full
    if key not in cache:
        cache[key] = _read_image(image, material_name)
    pixels, tiles, srgb, alpha, below = cache[key]
    return Texture(pixels, srgb, node.interpolation, node.extension, tiles, image.name), alpha, below


def _missing(image, material_name: str, path: str = "") -> BakeError:
    path = path or image.filepath or "no file path"
    return BakeError(
        f"The image '{image.name}' (Base Color of material '{material_name}') reads {path}, which cannot be "
        "loaded: fix its file path, or set the material's Diffuse Source to Custom"
    )


def _read_image(image, material_name: str):
    """(pixels or None, tiles or None, srgb, smallest alpha, share of values below 0) of an
    image, as Blender holds them."""
    if image.source == "TILED":
        tiles, srgb, alpha = _read_tiles(image, material_name)
        return None, tiles, srgb, alpha, _below_zero(list(tiles.values()))
    pixels, alpha = rgb_pixels(image)
    if pixels is None:
        raise _missing(image, material_name)
    below = _below_zero([pixels]) if image.is_float else 0.0
    srgb = image.colorspace_settings.name == SRGB
    if srgb and image.is_float:
        encoded = sampled_encoded(pixels)
        pixels, srgb = (pixels, False) if encoded is None else (encoded, True)
    return pixels, None, srgb, alpha, below


def sampled_encoded(pixels: np.ndarray) -> np.ndarray | None:
    """A float image of colour space sRGB (a 16-bit PNG or TIFF, an sRGB-tagged EXR) as
    Cycles samples it: sRGB-encoded again, to be interpolated so and decoded after, as
    8-bit images are (Blender hands its pixels over decoded to linear; measured against
    Cycles: a black and white checker at Linear interpolation, 0.221 at their midpoint
    where blending the linear values gave 0.508). None when a value lies outside 0–1, which
    the encoding would clamp, but for Blender's own rounding (a 16-bit white decodes to
    1.0000241): those are sampled linear."""
    if pixels.size and (pixels.min() < -DECODE_SLACK or pixels.max() > 1.0 + DECODE_SLACK):
        return None
    flat = pixels.reshape(-1, pixels.shape[-1])
    return files.srgb_encoded(flat, flat.shape[1]).reshape(pixels.shape)


def _below_zero(images: list[np.ndarray]) -> float:
    """The share of RGB values below 0 over ``images`` ((H, W, 3) each)."""
    values = sum(p[..., :3].size for p in images)
    if not values:
        return 0.0
    return sum(int(np.count_nonzero(p[..., :3] < 0.0)) for p in images) / values


def _read_tiles(image, material_name: str) -> tuple[dict[int, np.ndarray], bool, float]:
    """Every UDIM tile's pixels: from the packed files, else the tiles' files, else (8-bit
    images whose tiles exist only in memory, or have unsaved edits) from a copy saved
    into a temporary folder. Each is loaded by Blender itself, so it decodes as Blender does."""
    numbers = [tile.number for tile in image.tiles]
    with tempfile.TemporaryDirectory(prefix="shading-models-udim-") as folder:
        files = write_packed_tiles(image, folder) if image.packed_files else {}
        if not files:
            on_disk = _tile_files(image)
            complete = all(os.path.isfile(on_disk.get(n, "")) for n in numbers)
            if complete and not image.is_dirty:
                files = on_disk
            elif not image.is_float:
                files = _save_tiles(image, folder, numbers)
            else:
                missing = [n for n in numbers if not os.path.isfile(on_disk.get(n, ""))]
                if missing:
                    raise _missing(image, material_name, on_disk.get(missing[0], "") or f"tile {missing[0]}")
                raise BakeError(
                    f"The float UDIM image '{image.name}' (Base Color of material '{material_name}') has unsaved "
                    "tiles: save it (Image → Save All Images) or pack it first"
                )
        loaded = {}
        for number in numbers:
            path = files.get(number)
            if path is None or not os.path.isfile(path):
                raise _missing(image, material_name, path or f"tile {number}")
            loaded[number] = _load_file(path, image, material_name)
    srgb = image.colorspace_settings.name == SRGB
    tiles = {}
    for number, (pixels, is_float, _) in loaded.items():
        tiles[number] = sampled_encoded(pixels) if srgb and is_float else pixels  # every tile sRGB-encoded
    if any(tile is None for tile in tiles.values()):  # a float tile outside 0–1: every tile linear
        tiles = {number: srgb_decode(pixels).astype(np.float32) if not is_float else pixels
                 for number, (pixels, is_float, _) in loaded.items()}
        srgb = False
    return tiles, srgb, min((alpha for _, _, alpha in loaded.values()), default=1.0)


def _save_tiles(image, folder: str, numbers: list[int]) -> dict[int, str]:
    """A copy of an 8-bit tiled image's tiles as they are in memory, as lossless PNGs."""
    file_format = image.file_format
    try:
        if file_format != "PNG":
            image.file_format = "PNG"
        image.save(filepath=os.path.join(folder, "tile.<UDIM>.png"), save_copy=True)
    finally:
        if image.file_format != file_format:
            image.file_format = file_format
    return {n: os.path.join(folder, f"tile.{n}.png") for n in numbers}


def _tile_files(image) -> dict[int, str]:
    """Each tile's file on disk, from the image's ``<UDIM>`` (or ``<UVTILE>``) path."""
    path = bpy.path.abspath(image.filepath_raw, library=image.library)
    files = {}
    for tile in image.tiles:
        number = tile.number
        u, v = (number - 1001) % 10 + 1, (number - 1001) // 10 + 1
        files[number] = path.replace("<UDIM>", str(number)).replace("<UVTILE>", f"u{u}_v{v}")
    return files


def _load_file(path: str, image, material_name: str) -> tuple[np.ndarray, bool, float]:
    loaded = bpy.data.images.load(path, check_existing=False)
    try:
        pixels, alpha = rgb_pixels(loaded)
        if pixels is None:
            raise _missing(image, material_name, path)
        return pixels, bool(loaded.is_float), alpha
    finally:
        bpy.data.images.remove(loaded)


# --- one object's textures -------------------------------------------------------------------


def surface_textures(obj, materials: list, mesh, arrays, cache: dict | None = None):
    """(the core's ``SurfaceTextures`` or None, notes) for ``obj``, whose table rows are
    ``materials`` (``scene.row_materials``), of its (evaluated) ``mesh`` and its
    ``MeshArrays`` (whose faces name the rows; corners are looked at only for textures).

    Only rows that faces use are read; rows whose source is Cycles Albedo share one
    Cycles bake of the object (``albedo.py``). Notes: Base Colors that cannot be read
    (by node), and UDIM tiles that corners' UVs fall in but the image lacks (magenta, as
    in Cycles).
    """
    cache = {} if cache is None else cache
    used = set(rows_in_use(arrays.face_material, len(materials)).tolist())
    read: dict[str, np.ndarray] = {}

    def corner_uv(name: str) -> np.ndarray:  # each UV map read once (the albedo's overlap check reads it too)
        if name not in read:
            read[name] = corner_uvs_of(mesh, name)
        return read[name]

    notes: list[str] = []
    textures: list[Texture | None] = [None] * len(materials)
    uv_maps = [0] * len(materials)
    names: list[str] = []
    sources = {row: diffuse_source(m) for row, m in enumerate(materials) if row in used and m is not None}
    albedo_rows = [row for row, source in sources.items() if source.kind == "CYCLES_ALBEDO"]
    for row, source in sources.items():
        material = materials[row]
        if source.kind == "UNREADABLE":
            r, g, b = source.color
            notes.append(
                f"{source.problem}: Od is its Custom colour ({r:.3f}, {g:.3f}, {b:.3f}) instead; "
                "set its Diffuse Source to Cycles Albedo to bake any node setup"
            )
        if not (source.textured or row in albedo_rows):
            continue
        name = texture_uv_map(mesh, source, material.name)
        if name not in names:
            names.append(name)
        if source.textured:
            textures[row], alpha, below = read_texture(source, material.name, cache)
            if below:
                image = source.node.image
                notes.append(
                    f"The image '{image.name}' (Base Color of material '{material.name}', colour space "
                    f"'{image.colorspace_settings.name}') has {100 * below:.1f} % of its colour values below 0 in "
                    "Blender's working space (its gamut is wider than Rec.709): Od is clamped at 0 there, as Cycles does"
                )
            if alpha < 1.0:
                notes.append(
                    f"The image '{textures[row].name}' (Base Color of material '{material.name}') has texels with "
                    f"alpha down to {alpha:.2f}: Od is their colour as stored, which Cycles renders darker; set the "
                    "Diffuse Source to Cycles Albedo to follow Cycles"
                )
        else:
            resolution = max(materials[r].shading_models.albedo_resolution for r in albedo_rows)
            key = ("albedo", obj.name_full, name, resolution)
            if key not in cache:
                cache[key] = albedo.bake_albedo(obj, name, resolution)
                overlap = overlapping_texels(mesh, corner_uv(name), resolution)
                if overlap:
                    notes.append(
                        f"'{obj.name}': its UV map '{name}' covers {overlap:,} texels of the {resolution}² albedo "
                        "more than once (overlapping or stacked islands): Cycles Albedo is baked through it, so "
                        "faces that share texels read one albedo, the last baked there; give it a UV map without "
                        "overlaps (UV → Smart UV Project) for Cycles Albedo"
                    )
            textures[row] = cache[key]
        uv_maps[row] = names.index(name)
    if not names:
        return None, notes
    corner_uvs = tuple(corner_uv(name) for name in names)
    result = SurfaceTextures(tuple(textures), tuple(uv_maps), corner_uvs)
    for row, texture in enumerate(textures):
        if texture is not None and texture.tiles is not None:
            uv = corner_uvs[uv_maps[row]][arrays.corner_material == row]
            missing = missing_tiles(texture, uv)
            if missing:
                tiles = ", ".join(str(n) if n else "outside 1001–1999" for n in sorted(missing))
                notes.append(
                    f"'{obj.name}': {sum(missing.values()):,} corners of material '{materials[row].name}' lie in UDIM "
                    f"tiles the image '{texture.name}' does not have ({tiles}): they read magenta, as Cycles shows them"
                )
    return result, notes


def overlapping_texels(mesh, corner_uv: np.ndarray, resolution: int) -> int:
    """Texels of a ``resolution``² image that more than one of the mesh's UV triangles
    (``corner_uv``: its (L, 2) corner UVs) covers (a texel on a shared edge belongs to one:
    the raster's rule). A stranger's pass baked a cube after UV → Reset: every face read the
    last face's albedo, unsaid."""
    corners, _ = triangles(mesh)
    uv = np.take(corner_uv, corners.astype(np.intp), axis=0)
    writes, covered = 0, np.zeros(resolution * resolution, bool)
    for chunk in UVRaster(uv, resolution, resolution).chunks():
        writes += len(chunk.texel)
        covered[chunk.texel] = True
    return writes - int(np.count_nonzero(covered))


def texture_uv_map(mesh, source: DiffuseSource, material_name: str) -> str:
    """The UV map a texture source reads on ``mesh``; BakeError when the mesh lacks it."""
    if source.uv_map:
        if source.uv_map not in mesh.uv_layers:
            raise BakeError(
                f"{source.uv_node} of material '{material_name}' reads the UV map '{source.uv_map}', which "
                f"'{mesh.name}' does not have (it has: {', '.join(mesh.uv_layers.keys()) or 'none'})"
            )
        return source.uv_map
    name = _active_render_uv(mesh)
    if name:
        return name
    raise BakeError(
        f"Material '{material_name}' reads its Base Color from a texture through a UV map, but '{mesh.name}' has "
        "none: unwrap it (UV → Unwrap), or set the material's Diffuse Source to Custom"
    )

