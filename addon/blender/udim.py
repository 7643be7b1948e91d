"""Tiled (UDIM) images out: each baked tile as its own file, the image reading them.

Blender gives Python no way into a tile's pixels but tile 1001's: ``Image.pixels`` of a
tiled image is tile 1001 whichever tile is active (measured, bpy 5.0.1). So a UDIM bake
writes every tile it bakes to a file through OpenImageIO (``files.save_pixels``), points
the image's ``<UDIM>`` path at them, and reloads it:

- with ``filepath``: the files are the user's, ``<name>.<UDIM>.exr`` (``.<UDIM>`` is added
  before the extension when the path has no ``<UDIM>``);
- without: the files go into a temporary folder, the image is packed from them and the
  folder removed, so the .blend holds the bake (EXR float for float images, 8-bit PNG,
  sRGB-encoded, for 8-bit ones).

Tiles the bake does not reach are kept as they were: their packed bytes or files are
copied beside the baked ones (converted when the format differs), and a generated tile
(Image → New, Tiled) is rendered by Blender as a generated image of the same settings.

All or nothing: every file is written (old bytes kept) before any image is touched, and
a failure puts the files and images back.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import bpy
import numpy as np

from ..errors import BakeError
from ..shading.color import srgb_decode
from ..shading.udim import tile_offset
from . import files, paths
from .images import BYTE_SPACES, LINEAR, MAX_NAME_BYTES, SRGB, ImagePlan, check_output, write_packed_tiles
from .library import library_problem

TOKEN = "<UDIM>"


def udim_path(path: str) -> str:
    """``path`` with the ``<UDIM>`` token, added as ``.<UDIM>`` before the extension if missing."""
    if not path or TOKEN in path:
        return path
    root, extension = os.path.splitext(path)
    return f"{root}.{TOKEN}{extension}"


def tile_path(template: str, number: int) -> str:
    """The file of tile ``number``: ``<UDIM>`` (or ``<UVTILE>``, ``u1_v1`` for 1001) filled in."""
    u, v = tile_offset(number)
    return template.replace(TOKEN, str(number)).replace("<UVTILE>", f"u{u + 1}_v{v + 1}")


def is_tiled(name: str) -> bool:
    image = bpy.data.images.get(name)
    return image is not None and image.source == "TILED"


@dataclass(frozen=True)
class TiledPlan(ImagePlan):
    """What a UDIM bake will write into one tiled image, decided before anything is touched:
    an :class:`ImagePlan` and its tiles' files.

    ``template``: the files' ``<UDIM>`` path as the user gave it, or "" (packed). ``kept``: the
    image's tiles the bake leaves as they were (only known once the tiles are shaded:
    :func:`with_tiles`)."""

    template: str = ""
    file_format: str = ""
    depth: str = ""
    existing_tiles: tuple[int, ...] = ()
    tiles: tuple[int, ...] = field(default=())  # the tiles baked

    def with_tiles(self, tiles) -> TiledPlan:
        return replace(self, tiles=tuple(int(t) for t in tiles))

    @property
    def kept(self) -> tuple[int, ...]:
        return tuple(n for n in self.existing_tiles if n not in self.tiles)


def plan_tiled(
    name: str, width: int, height: int, float_buffer: bool, path: str = "", file_depth: str = "", baked=(),
) -> TiledPlan:
    """Check that ``name`` can take a UDIM bake (``path``: its ``<UDIM>`` file template, if
    any; ``baked``: the tiles the bake will write); raises BakeError, writes nothing."""
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        raise BakeError(f"The image name '{name[:24]}…' is longer than Blender's {MAX_NAME_BYTES} bytes: give a shorter name")
    image = bpy.data.images.get(name)
    notes: list[str] = []
    exists = image is not None
    if exists:
        problem = library_problem(image, f"The image '{image.name}'", "bake into another name")
        if problem:
            raise BakeError(problem)
        if image.source != "TILED":
            raise BakeError(
                f"The image '{image.name}' is not a tiled (UDIM) image: turn off UDIM, or bake into another name "
                "(a new name makes a tiled image)"
            )
        if image.is_dirty:
            raise BakeError(
                f"The tiled image '{image.name}' has unsaved changes, which Blender gives no access to: save it "
                "(Image → Save All Images) or pack it first"
            )
        if not path and bool(image.is_float) != float_buffer:  # a file given decides its own depth
            notes.append(f"'{image.name}' is {'a float' if image.is_float else 'an 8-bit'} image: baked at its depth to fit it")
        float_buffer = bool(image.is_float)
        colour_space = image.colorspace_settings.name
        if not float_buffer and colour_space not in BYTE_SPACES:
            raise BakeError(
                f"The 8-bit image '{image.name}' is in colour space '{colour_space}': a bake can store "
                f"{', '.join(BYTE_SPACES)} values only; set its colour space to one of them or bake into another name"
            )
        _check_sources(image, {int(n) for n in baked})
        notes.append(f"Undo will not bring back the previous tiles of '{image.name}'")
    template = udim_path(path)
    if TOKEN in os.path.dirname(template) or "<UVTILE>" in os.path.dirname(template):
        raise BakeError(
            f"The file path {path} has its tile token in a folder's name: Blender reads the tiles of one image "
            f"from one folder, so put {TOKEN} in the file name (for example //bakes/{{object}}.{TOKEN}.exr)"
        )
    if template:
        file_format, depth = _check_template(template, file_depth)
    else:
        file_format, depth = ("OPEN_EXR", "FLOAT") if float_buffer else ("PNG", "8")
    existing = tuple(t.number for t in image.tiles) if exists else ()
    srgb = not float_buffer
    return TiledPlan(
        name, width, height, float_buffer, exists, srgb, tuple(notes),
        template=template, file_format=file_format, depth=depth, existing_tiles=existing,
    )


def _check_template(template: str, file_depth: str) -> tuple[str, str]:
    """The tiles' (format, depth), by the one format check of all image files."""
    return check_output(tile_path(template, 1001), file_depth)


def _check_sources(image, baked: set[int]) -> None:
    """Every tile of ``image`` the bake keeps must be readable (packed, a file, or generated),
    or it could not be kept; a tile the bake writes anew needs nothing (its file may be gone)."""
    packed = {p.tile_number for p in image.packed_files}
    if packed or not image.filepath_raw:
        return
    for tile in image.tiles:
        if tile.number in packed or tile.number in baked:
            continue
        path = tile_path(bpy.path.abspath(image.filepath_raw), tile.number)
        if not os.path.isfile(path):
            raise BakeError(
                f"The tiled image '{image.name}' reads {path} for tile {tile.number}, which does not exist: fix its "
                "file path, or bake into another name"
            )


# --- writing -------------------------------------------------------------------------------


class _Files:
    """Files written by the bake, with the bytes they replaced, to put back on failure."""

    def __init__(self):
        self.old: dict[str, bytes | None] = {}

    def keep(self, path: str) -> None:
        if path not in self.old:
            self.old[path] = Path(path).read_bytes() if os.path.isfile(path) else None

    def restore(self) -> None:
        for path, data in self.old.items():
            if data is None:
                if os.path.isfile(path):
                    os.unlink(path)
            else:
                Path(path).write_bytes(data)


def _extension(file_format: str) -> str:
    return files.extensions(file_format)[0]


def _source_tiles(image, folder: str) -> dict[int, str]:
    """Each existing tile as a file: packed bytes written into ``folder``, else the tile's own
    file; generated tiles are absent (rendered by :func:`_generated_pixels`)."""
    sources = write_packed_tiles(image, folder)
    if not sources and image.filepath_raw:
        for tile in image.tiles:
            sources[tile.number] = tile_path(bpy.path.abspath(image.filepath_raw), tile.number)
    return sources


def _generated_pixels(image, tile) -> np.ndarray:
    """(H, W, 4) linear RGBA of a generated tile, as Blender generates it (a temporary
    generated image of the tile's settings; Blender holds an 8-bit one sRGB-encoded)."""
    width, height = tile.generated_width or tile.size[0], tile.generated_height or tile.size[1]
    temp = bpy.data.images.new("shading_models_tile", width, height, alpha=True, float_buffer=bool(image.is_float))
    try:
        temp.generated_type = tile.generated_type
        temp.generated_color = tile.generated_color
        buffer = np.empty(len(temp.pixels), np.float32)
        temp.pixels.foreach_get(buffer)
    finally:
        bpy.data.images.remove(temp)
    rgba = buffer.reshape(height, width, 4)
    if not image.is_float:
        rgba = np.concatenate([srgb_decode(rgba[..., :3]).astype(np.float32), rgba[..., 3:]], axis=2)
    return rgba


def _copy_tile(source: str, target: str, file_format: str, depth: str) -> None:
    """Copy a kept tile's file: its bytes when the format is the same, else converted."""
    if os.path.abspath(source) == os.path.abspath(target):
        return  # the tile's own file: left untouched
    if files.format_from_path(source) == file_format:
        shutil.copyfile(source, target)  # the same bytes: the tile exactly as it was
    else:
        files.save_pixels(files.read_pixels(source), target, file_format, depth)


@dataclass
class _Write:
    plan: TiledPlan
    tiles: dict[int, np.ndarray]  # tile → (W·H, 4) linear RGBA
    folder: str = ""  # the staging folder of a packed bake
    template_abs: str = ""  # where the files go
    image: object = None
    backup: dict | None = None
    created: str = ""


def commit_tiled(writes: list[tuple[TiledPlan, dict[int, np.ndarray]]]):
    """Write every (plan, tiles): all of them or, on any failure, none. Returns (results,
    rollback): results (image, saved template or "", created-folder line) per write;
    ``rollback()`` puts everything back (for a failure after this returns, e.g. in the
    ordinary images written next)."""
    jobs = [_Write(plan, tiles) for plan, tiles in writes]
    kept = _Files()
    staging = tempfile.mkdtemp(prefix="shading-models-udim-")
    try:
        for index, job in enumerate(jobs):  # every file first: no image is touched yet
            _write_files(job, kept, os.path.join(staging, str(index)))
        for job in jobs:
            _point_image(job)
    except BaseException:
        _rollback(jobs, kept)
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(staging, ignore_errors=True)
    results = [(job.image, str(paths.absolute(job.plan.template)) if job.plan.template else "", job.created) for job in jobs]
    return results, lambda: _rollback(jobs, kept)


def _write_files(job: _Write, kept: _Files, staging: str) -> None:
    """Write the job's baked tiles, and copies of the image's kept tiles, where its image will
    read them (the user's folder, or ``staging`` to be packed from); each file's old bytes go
    into ``kept`` first."""
    plan = job.plan
    os.makedirs(staging)
    if plan.template:
        target = paths.absolute(plan.template)
        job.created = paths.make_folder(paths.absolute(tile_path(plan.template, 1001)))
        job.template_abs = str(target)
    else:
        job.folder = os.path.join(staging, "tiles")
        os.makedirs(job.folder)
        job.template_abs = os.path.join(job.folder, f"{paths.safe_part(plan.name)}.{TOKEN}{_extension(plan.file_format)}")
    for number, rgba in sorted(job.tiles.items()):
        path = tile_path(job.template_abs, number)
        kept.keep(path)
        files.save_pixels(rgba.reshape(plan.height, plan.width, 4), path, plan.file_format, plan.depth)
    if not plan.kept:
        return
    image = bpy.data.images[plan.name]
    sources = _source_tiles(image, staging)
    for tile in image.tiles:
        if tile.number not in plan.kept:
            continue
        path = tile_path(job.template_abs, tile.number)
        kept.keep(path)
        if tile.number in sources:
            _copy_tile(sources[tile.number], path, plan.file_format, plan.depth)
        else:
            files.save_pixels(_generated_pixels(image, tile), path, plan.file_format, plan.depth)


def _state(image) -> dict:
    """What :func:`_point_image` changes on an existing image, with its packed bytes."""
    return {
        "filepath": image.filepath_raw,
        "packed": [(p.tile_number, os.path.splitext(p.filepath)[1], bytes(p.packed_file.data)) for p in image.packed_files],
        "colour_space": image.colorspace_settings.name,
        "fake_user": image.use_fake_user,
        "tiles": [t.number for t in image.tiles],
    }


def _point_image(job: _Write) -> None:
    """Create the image or point it at the files written, reload it, and pack it when no
    file of the user's holds the bake (or it was packed already)."""
    plan = job.plan
    image = bpy.data.images.get(plan.name)
    if image is None:
        first = min(job.tiles)
        image = bpy.data.images.new(plan.name, plan.width, plan.height, alpha=True, float_buffer=plan.float_buffer, tiled=True)
        job.image = image
        image.use_fake_user = True  # a bake nobody uses yet must survive saving the .blend
        if first != 1001:
            image.tiles.new(first)
    else:
        job.image, job.backup = image, _state(image)
        if not image.users:
            image.use_fake_user = True
    was_packed = bool(image.packed_files)
    if was_packed:
        image.unpack(method="REMOVE")  # reloading a packed image would keep its old bytes
    for number in sorted(job.tiles):
        if image.tiles.get(number) is None:
            image.tiles.new(number)
    image.filepath_raw = job.template_abs if not plan.template else plan.template
    image.source = "TILED"
    image.reload()
    colour_space = SRGB if files.is_encoded(plan.file_format, plan.depth) else LINEAR
    if image.colorspace_settings.name != colour_space:
        image.colorspace_settings.name = colour_space
    if not plan.template or was_packed:
        image.pack()
    if not plan.template:
        old = job.backup["filepath"] if job.backup else ""
        image.filepath_raw = old or f"//{paths.safe_part(plan.name)}.{TOKEN}{_extension(plan.file_format)}"
        # Each packed tile remembers the file it was packed from, the staging folder that is
        # about to go: it is where "Unpack → Write Original" would write. Name the image's own.
        for packed in image.packed_files:
            packed.filepath = tile_path(image.filepath_raw, packed.tile_number)


def _rollback(jobs: list[_Write], kept: _Files) -> None:
    kept.restore()
    for job in reversed(jobs):
        image = job.image
        if image is None:
            continue
        if job.backup is None:
            bpy.data.images.remove(image)
            continue
        _restore(image, job.backup)


def _restore(image, backup: dict) -> None:
    """Put an existing tiled image back: its file path, its packed bytes, its tiles."""
    if image.packed_files:
        image.unpack(method="REMOVE")
    for tile in list(image.tiles):
        if tile.number not in backup["tiles"]:
            image.tiles.remove(tile)
    if backup["packed"]:
        with tempfile.TemporaryDirectory(prefix="shading-models-udim-") as folder:
            extension = backup["packed"][0][1] or ".png"
            for number, ext, data in backup["packed"]:
                with open(os.path.join(folder, f"restore.{number}{ext or extension}"), "wb") as out:
                    out.write(data)
            image.filepath_raw = os.path.join(folder, f"restore.{TOKEN}{extension}")
            image.reload()
            image.pack()
    image.filepath_raw = backup["filepath"]
    if not backup["packed"]:
        image.reload()
    if image.colorspace_settings.name != backup["colour_space"]:
        image.colorspace_settings.name = backup["colour_space"]
    image.use_fake_user = backup["fake_user"]
