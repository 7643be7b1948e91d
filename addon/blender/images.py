"""The image target's side of the bridge: triangles and UVs in, image pixels out."""

from __future__ import annotations

import os
from dataclasses import dataclass

import bpy
import numpy as np

from ..errors import BakeError
from . import files, paths
from .library import library_problem

LINEAR = "Linear Rec.709"  # Blender's name for linear sRGB primaries (4.5 and 5.x)
SRGB = "sRGB"
BYTE_SPACES = (SRGB, LINEAR, "Non-Color")  # what an 8-bit bake can store: encoded, or linear as is


def triangles(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Blender's loop triangles: (T, 3) corner indices and (T,) face of each.

    Each read the way bpy copies it raw: the corners into uint32 (0.07 against 6.2 ms for
    65k triangles' corners into int32), the faces from ``loop_triangle_polygons`` into int32
    (195,840 triangles, bpy 5.0.1: 0.03 ms, against 7.3 ms for ``loop_triangles``'
    ``polygon_index`` into uint32 and 14.2 into int32).
    """
    mesh.calc_loop_triangles()
    count = len(mesh.loop_triangles)
    corners = np.empty(count * 3, np.uint32)
    faces = np.empty(count, np.int32)
    mesh.loop_triangles.foreach_get("loops", corners)
    mesh.loop_triangle_polygons.foreach_get("value", faces)
    return corners.astype(np.int64).reshape(count, 3), faces.astype(np.int64)


def uv_map_name(mesh, requested: str, owner: str = "") -> str:
    """The UV map to bake through: the requested one, else the active render UV map.

    ``owner``: the object's name, which the messages use (the user selected the object;
    its mesh often has another name, 'Cube' …); the mesh's when not given."""
    who = owner or mesh.name
    if requested:
        if requested not in mesh.uv_layers:
            raise BakeError(f"'{who}' has no UV map '{requested}' (it has: {', '.join(mesh.uv_layers.keys()) or 'none'})")
        return requested
    for layer in mesh.uv_layers:
        if layer.active_render:
            return layer.name
    raise BakeError(f"'{who}' has no UV map: unwrap it (UV → Unwrap) or bake to a colour attribute")


def no_texel_error(objects: list, depsgraph, uv_map: str, size: tuple[int, int], tiled: bool) -> str:
    """Why the UV triangles of ``objects`` cover no texel centre of a ``size`` image (or of
    any UDIM tile when ``tiled``), with what to do; read from their UVs, only when it happens."""
    names = ", ".join(repr(obj.name) for obj in objects)
    corners = []
    for obj in objects:
        mesh = obj.evaluated_get(depsgraph).data
        triangle_corners, _ = triangles(mesh)
        corners.append(corner_uvs(mesh, uv_map_name(mesh, uv_map, obj.name))[triangle_corners])
    uv = np.concatenate(corners) if corners else np.zeros((0, 3, 2))
    edges = uv[:, 1:] - uv[:, :1]
    area = 0.5 * np.abs(edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 0, 1] * edges[:, 1, 0])
    width, height = size
    if not len(uv) or not np.any(area * width * height > 1e-9):
        return (f"The bake covers no texel: the UV map of {names} has no area (every UV triangle is a point or a "
                "line): unwrap it (UV → Unwrap) and bake again")
    u, v = uv[..., 0], uv[..., 1]
    if tiled and not np.any((u >= 0.0) & (u < 10.0) & (v >= 0.0)):
        return (f"The bake covers no texel: the UVs of {names} lie outside every UDIM tile (the tiles hold "
                "0 ≤ u < 10, v ≥ 0): move them into the tiles (UV Editor) and bake again")
    if not tiled and not np.any((u > 0.0) & (u < 1.0) & (v > 0.0) & (v < 1.0)):
        return (f"The bake covers no texel: the UVs of {names} lie outside 0–1, the only UV tile an ordinary image "
                "holds: turn on UDIM to bake the tiles they reach, or move them into 0–1 (UV Editor)")
    return (f"The bake covers no texel: the UV triangles of {names} are too small to hold the centre of a texel of "
            f"the {width}×{height} image: raise the resolution, or scale the UV islands up (UV Editor)")


def corner_uvs(mesh, name: str) -> np.ndarray:
    """(L, 2) UV of every face corner."""
    buffer = np.empty(len(mesh.loops) * 2, np.float32)
    mesh.attributes[name].data.foreach_get("vector", buffer)
    return buffer.reshape(-1, 2).astype(np.float64)


# A datablock's name, without the terminating NUL: 63 bytes in Blender 4.5, 255 from 5.0
# (measured: bpy 4.5.17, 5.0.1, 5.3.1 keep that many bytes of a longer name).
MAX_NAME_BYTES = 255 if bpy.app.version >= (5, 0, 0) else 63
# Image.depth of images without an alpha channel: grey (8 bits), RGB in 8 and 16 bits, float RGB.
NO_ALPHA_DEPTHS = (8, 24, 48, 96)
UNSAVED = "shading_models_unsaved"  # custom property: pixels baked here and held by no file yet


@dataclass(frozen=True)
class ImagePlan:
    """What a bake will write into one image, decided before anything is touched.

    An existing image keeps its depth (8-bit stays 8-bit, float stays float) and its
    colour space; ``notes`` say where that differs from what was asked. ``srgb``: the
    pixels are stored sRGB-encoded (8-bit sRGB images); float buffers always hold linear
    values, whatever their colour space is called (a 16-bit sRGB PNG reads back linear,
    measured).
    """

    name: str
    width: int
    height: int
    float_buffer: bool
    exists: bool
    srgb: bool
    notes: tuple[str, ...] = ()
    # PREMUL for pixels written premultiplied (the preview's antialiased sheet): a float
    # image packed with STRAIGHT alpha reopens with its colour multiplied by alpha once
    # more (measured, bpy 5.0.1: 0.16 at alpha 0.25 reopened as 0.04); PREMUL round-trips.
    alpha_mode: str = "STRAIGHT"
    # The image reads a file that cannot be loaded (deleted, truncated, corrupted) and the
    # bake saves that very file: its pixels are made anew (``_regenerate``) and the file rewritten.
    damaged: bool = False
    resized: bool = False  # an existing image of another size: Blender makes its pixels anew

    @property
    def pixels_held(self) -> bool:
        """Blender holds this image's pixels at the bake's size already (the memory baseline
        has them): an existing image neither resized nor made anew."""
        return self.exists and not self.resized and not self.damaged


def plan_image(
    name: str, width: int, height: int, float_buffer: bool, file: str = "", alpha_mode: str = "STRAIGHT"
) -> ImagePlan:
    """Check that ``name`` can take the bake, and how (``file``: where it will be saved, if
    anywhere); raises BakeError, writes nothing."""
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        raise BakeError(
            f"The image name '{name[:24]}…' is {len(name.encode('utf-8'))} bytes long: Blender's names hold "
            f"{MAX_NAME_BYTES} bytes at most; give a shorter name"
        )
    image = bpy.data.images.get(name)
    if image is None:
        return ImagePlan(name, width, height, float_buffer, False, not float_buffer, (), alpha_mode)
    problem = library_problem(image, f"The image '{image.name}'", "bake into another name")
    if problem:
        raise BakeError(problem)
    if image.source not in ("GENERATED", "FILE"):
        raise BakeError(f"The image '{image.name}' is a {image.source.lower()}, not a still image: choose another name")
    notes = []
    damaged = image.source == "FILE" and not len(image.pixels)  # asking for the pixels loads the file
    if damaged:
        # Its pixels are gone; a bake that saves a file gives it new ones and the file to
        # read them from (a damaged output blocked its own re-bake: issue 26). Without a
        # file the bake would be packed over a link the user may mean to fix.
        if not file:
            raise BakeError(
                f"The image '{image.name}' reads a file that cannot be loaded ({image.filepath or 'no path'}): "
                "fix its file path, or bake into another name, or save the bake to a file"
            )
        if image.filepath and reads_file(image, file):
            notes.append(f"'{image.name}' read {image.filepath}, which cannot be loaded (deleted or damaged): the "
                         "bake writes it anew")
        else:
            notes.append(f"'{image.name}' read {image.filepath or 'no file'}, which cannot be loaded: it reads the "
                         f"bake's file {file} from now on (the other file is left as it is)")
        return ImagePlan(name, width, height, float_buffer, True, not float_buffer, tuple(notes), alpha_mode, True)
    if file:
        pass  # the image will read the file the bake saves, at that file's depth
    elif image.is_float != float_buffer:
        depth = "a float" if image.is_float else "an 8-bit"
        notes.append(f"'{image.name}' is {depth} image: baked at its depth to fit it")
    if not file and image.source == "FILE" and image.filepath:  # a packed generated image has no file
        notes.append(
            f"'{image.name}' reads {image.filepath or 'a file'}: that file is not changed; the bake is packed into "
            "the .blend when it is saved (unpacking it to the original file would replace the bake by the file)"
        )
    # Blender's undo keeps no image pixels (measured: after undo the bake is still shown,
    # and dropped when the .blend is saved): say so rather than let undo look complete.
    notes.append(f"Undo will not bring back the previous pixels of '{image.name}'")
    colour_space = image.colorspace_settings.name
    if not image.is_float and colour_space not in BYTE_SPACES:
        raise BakeError(
            f"The 8-bit image '{image.name}' is in colour space '{colour_space}': a bake can store "
            f"{', '.join(BYTE_SPACES)} values only; set its colour space to one of them or bake into another name"
        )
    if tuple(image.size) != (width, height):
        notes.append(f"'{image.name}' was {image.size[0]}×{image.size[1]}: resized to {width}×{height}")
    if not file and image.depth in NO_ALPHA_DEPTHS:
        # Blender packs an image at its own channels: an RGB one reopens with alpha 1 everywhere.
        notes.append(
            f"'{image.name}' has no alpha channel: the texels the bake leaves empty (alpha 0) read back opaque "
            "black once the .blend is saved and reopened; bake into a new image to keep them transparent"
        )
    srgb = not image.is_float and colour_space == SRGB
    return ImagePlan(name, width, height, image.is_float, True, srgb, tuple(notes), alpha_mode,
                     resized=tuple(image.size) != (width, height))


def reads_file(image, path: str) -> bool:
    """True when ``image``'s file is ``path`` (both may be Blender-relative)."""
    return paths.absolute(bpy.path.abspath(image.filepath_raw, library=image.library)) == paths.absolute(path)


def _regenerate(image, plan: ImagePlan) -> None:
    """Give an image whose file cannot be loaded a buffer of the plan's size and depth
    (a generated one), so the bake can fill it; saving points it at the file again."""
    image.source = "GENERATED"
    image.generated_width, image.generated_height = plan.width, plan.height
    image.use_generated_float = plan.float_buffer
    colour_space = LINEAR if plan.float_buffer else SRGB
    if image.colorspace_settings.name != colour_space:
        image.colorspace_settings.name = colour_space


class _Backup:
    """An existing image's size, pixels and file link, to put back if the bake fails.
    ``pixels`` False: its settings only, for an image whose pixels nothing can fail after
    (:func:`commit_images`)."""

    def __init__(self, image, pixels: bool = True):
        self.size = tuple(image.size)
        self.filepath, self.source = image.filepath_raw, image.source
        self.fake_user, self.alpha_mode = image.use_fake_user, image.alpha_mode
        self.colour_space = image.colorspace_settings.name
        self.pixels = read_pixels(image) if pixels else None

    def restore(self, image) -> None:
        if image.filepath_raw != self.filepath:
            image.filepath_raw = self.filepath
        if image.source != self.source:
            image.source = self.source
        if self.pixels is None:  # its pixels were not written
            image.use_fake_user = self.fake_user
            if image.alpha_mode != self.alpha_mode:
                image.alpha_mode = self.alpha_mode
            return
        if not len(self.pixels):  # a file that could not be loaded: reading it again is what it was
            image.use_fake_user = self.fake_user
            if image.colorspace_settings.name != self.colour_space:  # _regenerate set its own
                image.colorspace_settings.name = self.colour_space
            image.reload()
            return
        _resize(image, *self.size)
        image.use_fake_user = self.fake_user
        if image.alpha_mode != self.alpha_mode:
            image.alpha_mode = self.alpha_mode
        image.pixels.foreach_set(self.pixels)
        image.update()


def read_pixels(image) -> np.ndarray:
    """The image's pixels as Blender holds them (flat float32)."""
    buffer = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(buffer)
    return buffer


def rgb_pixels(image) -> tuple[np.ndarray | None, float]:
    """(H, W, 3) float32 RGB as Blender holds the image (rows from the bottom), or None
    when it has no pixels (a file that cannot be loaded), and its smallest alpha (1 when
    it has no alpha channel). Asking for the pixels loads the file."""
    width, height = image.size
    count = len(image.pixels)
    if not count or not width or not height:
        return None, 1.0
    buffer = np.empty(count, np.float32)
    image.pixels.foreach_get(buffer)
    channels = count // (width * height)
    buffer = buffer.reshape(height, width, channels)
    alpha = float(buffer[:, :, channels - 1].min()) if channels in (2, 4) else 1.0
    if channels >= 3:
        return np.ascontiguousarray(buffer[:, :, :3]), alpha
    return np.ascontiguousarray(np.repeat(buffer[:, :, :1], 3, axis=2)), alpha  # grey (and alpha)


def _resize(image, width: int, height: int) -> None:
    if tuple(image.size) == (width, height):
        return
    if image.source == "GENERATED":
        image.generated_width, image.generated_height = width, height
    else:
        image.scale(width, height)


def _new_image(plan: ImagePlan):
    image = bpy.data.images.new(plan.name, plan.width, plan.height, alpha=True, float_buffer=plan.float_buffer)
    image.use_fake_user = True  # a bake nobody uses yet must survive saving the .blend
    image.alpha_mode = plan.alpha_mode
    colour_space = LINEAR if plan.float_buffer else SRGB
    if image.colorspace_settings.name != colour_space:
        image.colorspace_settings.name = colour_space
    return image


def commit_images(writes: list[tuple[ImagePlan, np.ndarray, str, str]]) -> list[tuple[object, str, str]]:
    """Write every (plan, linear RGBA, file path, file depth): all of them or, on any failure, none.

    Each image is created (with a fake user) or resized and filled in place, so materials
    using it keep working; then each file is saved. Images without a file are marked to be
    packed into the .blend when it is saved (``pack_unsaved``), so no bake is lost by saving.
    A missing folder is created (``paths``). Returns (image, saved path or "", report line
    of a created folder or "") per write.

    An existing image's pixels are copied first, to be put back, unless nothing can fail
    once they are written: the last image, of its own size, with no file to save (a re-bake
    into the same image, the common case). Its one ``foreach_set`` is whole or not at all,
    and the copy cost as much as the write: 256 MiB and ~70 ms at 4096² (bpy 5.0.1).
    """
    done: list[tuple[object, _Backup | None]] = []
    results = []
    saving = any(path for _, _, path, _ in writes)
    try:
        for index, (plan, rgba, _, _) in enumerate(writes):
            image = bpy.data.images.get(plan.name)
            if image is None:
                image = _new_image(plan)
                done.append((image, None))
            else:
                last = index == len(writes) - 1 and not saving
                untouched = not plan.damaged and tuple(image.size) == (plan.width, plan.height)
                done.append((image, _Backup(image, pixels=not (last and untouched))))
                if plan.damaged:
                    _regenerate(image, plan)
                _resize(image, plan.width, plan.height)
                if not image.users:  # no material uses it: without a fake user saving would drop the bake
                    image.use_fake_user = True
                if plan.alpha_mode == "PREMUL" and image.alpha_mode != "PREMUL":  # asked only for our own sheet
                    image.alpha_mode = "PREMUL"
            write_image(image, rgba, plan.srgb)
        for (plan, rgba, path, depth), (image, _) in zip(writes, done, strict=True):
            saved = created = ""
            if path:
                created = paths.make_folder(paths.absolute(path))
                saved = save_image(image, rgba.reshape(plan.height, plan.width, 4), path, depth)
                if UNSAVED in image:
                    del image[UNSAVED]
            else:
                image[UNSAVED] = True  # packed on save; a packed image's old bytes are replaced then
            results.append((image, saved, created))
    except BaseException:
        for image, backup in reversed(done):
            if backup is None:
                bpy.data.images.remove(image)
            else:
                backup.restore(image)
        raise
    return results


def pack_unsaved() -> list[str]:
    """Pack every image a bake wrote that no file holds yet; returns their names.

    Runs before the .blend is saved (a ``save_pre`` handler): Blender does not store a
    generated or edited image's pixels in the .blend unless they are packed, so a bake
    without a file would reopen black. Packing is deferred to saving because it costs
    more than the bake itself for 8-bit images (PNG: 0.26 s at 1024², 4.5 s at 4096²,
    against 0.03 s and 1.0 s for float EXR; measured, bpy 5.0.1).

    Only while no file holds the bake: an image saved to a file since (Image → Save As) and
    not edited after is the user's file image now, and packing it would embed a copy the
    .blend then reads instead of that file (measured: it was packed once its pixels had
    been looked at); its mark is dropped.
    """
    packed = []
    for image in bpy.data.images:
        if not image.get(UNSAVED) or image.library is not None:
            continue
        if image.source == "FILE" and not image.is_dirty:  # a file holds exactly these pixels
            del image[UNSAVED]
        elif image.has_data:
            space = image.colorspace_settings
            # A float buffer is packed as OpenEXR of its scene-linear values; an image still
            # marked with its file's colour space (a 16-bit PNG's sRGB) would be decoded a
            # second time when read back (measured: mean 0.368 reopened as 0.161). Marked
            # linear after packing, it reads back the packed values as they are.
            recode = image.is_float and not space.is_data and space.name != LINEAR
            image.pack()
            if recode:
                space.name = LINEAR
            del image[UNSAVED]
            packed.append(image.name)
    return packed


def image_pixels(linear_rgba: np.ndarray, srgb: bool) -> np.ndarray:
    """What ``Image.pixels`` must hold, (N, 4) float32: sRGB-encoded for 8-bit sRGB images,
    else linear (Blender stores byte pixels as given, measured: 0.5 reads back as 128/255)."""
    if not srgb:
        return np.asarray(linear_rgba, np.float32)
    return files.srgb_encoded(linear_rgba, 3)


def write_image(image, linear_rgba: np.ndarray, srgb: bool) -> None:
    """Fill the image with (W·H, 4) linear RGBA, rows from the bottom, in one foreach_set
    (sRGB-encoded first when ``srgb``)."""
    image.pixels.foreach_set(np.ascontiguousarray(image_pixels(linear_rgba, srgb)).ravel())
    image.update()


def save_image(image, pixels: np.ndarray, path: str, file_depth: str = "") -> str:
    """Save (H, W, 4) linear pixels through OpenImageIO and point ``image`` at the file.

    ``path`` may be Blender-relative (``//``); the image keeps it as given. Afterwards the
    image is a file image: Blender reads it back from disk, with the colour space of what
    was written (linear for float files, sRGB for 8- and 16-bit ones).
    """
    check_output(path, file_depth)
    absolute = paths.absolute(path)
    file_format = files.format_from_path(absolute)
    depth = file_depth or files.depth_choices(file_format)[0]
    files.save_pixels(pixels, absolute, file_format, depth)
    image.filepath_raw = path
    if image.packed_file is not None:
        # Reloading a packed image keeps its old packed pixels ("Keeping packed image"):
        # pack the bake, which the image holds already, in their place.
        image.pack()
        return str(absolute)
    image.source = "FILE"
    image.reload()
    colour_space = SRGB if files.is_encoded(file_format, depth) else LINEAR
    if image.colorspace_settings.name != colour_space:
        image.colorspace_settings.name = colour_space
    return str(absolute)


def check_output(path: str, file_depth: str = "") -> tuple[str, str]:
    """Fail before any baking when ``path`` cannot be written as asked (``file_depth``
    empty: the format's default); returns the file's (format, depth). A missing folder is
    fine: it is created on saving."""
    target = paths.absolute(path)
    try:
        file_format = files.format_from_path(target)
    except ValueError as error:
        raise BakeError(str(error)) from None
    depth = file_depth or files.depth_choices(file_format)[0]
    if depth not in files.depth_choices(file_format):
        raise BakeError(f"{file_format} files cannot be {depth}: choose one of {', '.join(files.depth_choices(file_format))}")
    paths.missing_folder(target)
    return file_format, depth


def write_packed_tiles(image, folder: str) -> dict[int, str]:
    """A tiled image's packed tiles as files in ``folder`` (``packed.<tile>.<ext>``, the bytes
    as packed): tile number → path. Blender reads other tiles than 1001 from files only."""
    written = {}
    for packed in image.packed_files:
        extension = os.path.splitext(packed.filepath)[1] or ".png"
        path = os.path.join(folder, f"packed.{packed.tile_number}{extension}")
        with open(path, "wb") as out:
            out.write(packed.packed_file.data)
        written[packed.tile_number] = path
    return written
