"""UDIM image bakes: each UV tile into its tile of a tiled image (docs/image-bakes.md, "UDIM").

The reference for every tile is the same bake into an ordinary image through a second UV
map holding the UVs shifted by the tile's offset: the rasteriser clips both alike, so each
tile must equal its ordinary bake texel for texel, margin included. UVs are multiples of
1/8, so the shift is exact in float32 and float64 alike.
"""

import importlib
import math
import os

import bpy
import numpy as np
import pytest

import scenes
import state
from scenes import select_only

pytestmark = pytest.mark.usefixtures("survives_reopen")

SIZE = 64
TILES = {1001: (0, 0), 1002: (1, 0), 1011: (0, 1), 1012: (1, 1)}


def spanning_grid(name="Span"):
    """A bumpy 7×8 grid whose UVs (i/4 + 1/8, j/4) run over tiles 1001, 1002, 1011 and a corner
    of 1012; quads straddle the u = 1 border (a triangle crosses tiles), and the quads with
    u > 1.125, v > 1 are left out (no UV reaches most of 1012)."""
    columns, rows = 8, 9
    vertices = [(i / 4 - 1, j / 4 - 1, 0.15 * math.sin(1.7 * i) * math.cos(1.3 * j)) for j in range(rows) for i in range(columns)]
    faces = [
        (j * columns + i, j * columns + i + 1, (j + 1) * columns + i + 1, (j + 1) * columns + i)
        for j in range(rows - 1) for i in range(columns - 1)
        if not (i >= 4 and j >= 4)
    ]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices, [], faces)
    mesh.shade_smooth()
    uv = mesh.uv_layers.new(name="UVMap")
    corner_vertex = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", corner_vertex)
    i, j = corner_vertex % columns, corner_vertex // columns
    coords = np.stack([i / 4 + 1 / 8, j / 4], axis=1).astype(np.float32)
    uv.data.foreach_set("uv", coords.ravel())
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj, coords


def shifted_map(obj, coords, tile):
    """A UV map holding the UVs shifted by ``tile``'s offset (exact: multiples of 1/8)."""
    u, v = TILES[tile]
    layer = obj.data.uv_layers.new(name=f"Shift{tile}")
    layer.data.foreach_set("uv", (coords - np.array([u, v], np.float32)).ravel())
    obj.data.uv_layers.active_index = 0
    for layer in obj.data.uv_layers:
        layer.active_render = layer.name == "UVMap"
    return f"Shift{tile}"


def reference_tiles(obj, coords, **options):
    """Each tile's bake into an ordinary image through the shifted UVs: {tile: (H, W, 4)}, covered tiles only."""
    out = {}
    for tile in TILES:
        uv_map = shifted_map(obj, coords, tile)
        name = f"Ref{tile}"
        assert bake(name=name, uv_map=uv_map, **options) == {"FINISHED"}
        image = bpy.data.images[name]
        pixels = scenes.image_pixels(name)
        if (pixels[..., 3] > 0).any():
            out[tile] = pixels
        bpy.data.images.remove(image)
        obj.data.uv_layers.remove(obj.data.uv_layers[uv_map])
    return out


def bake(**options):
    options = {"resolution": SIZE, "margin": 2, **options}
    return bpy.ops.shading_models.bake(target="IMAGE", **options)


def tile_pixels(image, files, folder):
    """{tile: (H, W, 4) linear RGBA, bottom row first} read from the image's packed bytes or its files."""
    out = {}
    packed = {p.tile_number: p for p in image.packed_files}
    for tile in image.tiles:
        if tile.number in packed:
            path = os.path.join(folder, f"tile.{tile.number}{os.path.splitext(packed[tile.number].filepath)[1]}")
            with open(path, "wb") as stream:
                stream.write(packed[tile.number].packed_file.data)
        else:
            path = bpy.path.abspath(image.filepath_raw).replace("<UDIM>", str(tile.number))
        out[tile.number] = files.read_pixels(path)
    return out


@pytest.fixture
def grid():
    scenes.sun()
    scenes.camera()
    obj, coords = spanning_grid()
    select_only(obj)
    return obj, coords


def visible(rgba):
    return np.concatenate([rgba[..., :3] * rgba[..., 3:], rgba[..., 3:]], axis=-1)


@pytest.mark.parametrize("model", ["PHONG", "GOURAUD"])
def test_a_new_udim_bake_packs_every_tile_equal_to_its_bake_into_an_ordinary_image(grid, files, tmp_path, model):
    obj, coords = grid
    expected = reference_tiles(obj, coords, model=model)
    assert set(expected) == {1001, 1002, 1011, 1012}, "the grid reaches four tiles (1012 at its corner only)"
    assert bake(model=model, name="Tiles", udim=True) == {"FINISHED"}
    image = bpy.data.images["Tiles"]
    assert image.source == "TILED" and image.is_float
    assert sorted(t.number for t in image.tiles) == sorted(expected)
    assert sorted(p.tile_number for p in image.packed_files) == sorted(expected), "packed: the .blend holds the bake"
    # Unpacking writes where the image says, not into the bake's (deleted) staging folder.
    assert image.filepath_raw == "//Tiles.<UDIM>.exr"
    assert sorted(p.filepath for p in image.packed_files) == sorted(f"//Tiles.{t}.exr" for t in expected)
    got = tile_pixels(image, files, tmp_path)
    for tile, pixels in expected.items():
        np.testing.assert_array_equal(visible(got[tile]), visible(pixels), err_msg=f"tile {tile}")
    # Tile 1001 is also what Image.pixels holds.
    np.testing.assert_array_equal(visible(scenes.image_pixels("Tiles")), visible(expected[1001]))


def test_margins_stay_inside_their_tile(grid, files, tmp_path):
    """The grid's u = 1 border cuts quads: tile 1001's texels right of the last covered
    column get its own margin, and 1002's left column no colour from 1001's side."""
    obj, coords = grid
    assert bake(model="PHONG", name="Tiles", udim=True, margin=40) == {"FINISHED"}
    tiles = tile_pixels(bpy.data.images["Tiles"], files, tmp_path)
    assert bake(model="PHONG", name="NoMargin", udim=True, margin=0) == {"FINISHED"}
    bare = tile_pixels(bpy.data.images["NoMargin"], files, tmp_path)
    for tile, pixels in tiles.items():
        covered = bare[tile][..., 3] > 0
        np.testing.assert_array_equal(pixels[covered], bare[tile][covered], err_msg=f"tile {tile}: covered texels")
        assert (pixels[..., 3] > 0).sum() > covered.sum(), f"tile {tile} got a margin"
    # Tile 1012 holds the strip u ∈ [1, 1.125] of the straddling quads, columns 0–7 of its
    # 64: the 40-texel margin reaches column 47 and no further, and nothing comes from 1011.
    columns = (tiles[1012][..., 3] > 0).any(axis=0)
    assert (bare[1012][..., 3] > 0).any(axis=0).nonzero()[0].tolist() == list(range(8))
    assert columns.nonzero()[0].tolist() == list(range(48))


def test_the_users_tiled_image_keeps_the_tiles_no_uv_reaches(grid, files, tmp_path):
    """Image → New with Tiled: 1001 and a tile 1005 no UV reaches, generated blank colour."""
    obj, coords = grid
    image = bpy.data.images.new("Mine", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    image.tiles[0].generated_color = (0.2, 0.4, 0.6, 1.0)
    far = image.tiles.new(1005)
    far.generated_type = "BLANK"
    far.generated_color = (0.9, 0.1, 0.1, 1.0)
    far.generated_width, far.generated_height = 32, 16  # a tile of its own size
    material = bpy.data.materials.new("UsesMine")  # the user's material reading the image
    if material.node_tree is None:  # Blender 4.5 makes new materials without nodes
        material.use_nodes = True
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    obj.data.materials.append(material)
    expected = reference_tiles(obj, coords, model="PHONG")
    assert bake(model="PHONG", name="Mine") == {"FINISHED"}, "an existing tiled image is baked tile by tile"
    assert bpy.data.images["Mine"] is image and node.image is image
    assert sorted(t.number for t in image.tiles) == sorted([*expected, 1005])
    got = tile_pixels(image, files, tmp_path)
    for tile, pixels in expected.items():
        np.testing.assert_array_equal(visible(got[tile]), visible(pixels), err_msg=f"tile {tile}")
    far_colour = scenes.srgb_decode(np.array([0.9, 0.1, 0.1]))  # Blender generates float tiles from the sRGB colour
    assert got[1005].shape == (16, 32, 4)
    np.testing.assert_allclose(got[1005][..., :3], np.broadcast_to(far_colour, (16, 32, 3)), atol=1e-6)
    np.testing.assert_array_equal(got[1005][..., 3], 1.0)


def test_a_udim_bake_saves_one_file_per_tile_and_keeps_the_files_of_other_tiles(grid, files, tmp_path):
    obj, coords = grid
    expected = reference_tiles(obj, coords, model="PHONG")
    folder = tmp_path / "bakes"
    folder.mkdir()
    other = np.full((SIZE, SIZE, 4), 0.5, np.float32)
    files.save_pixels(other, folder / "old.1003.exr", "OPEN_EXR", "FLOAT")
    files.save_pixels(other, folder / "old.1001.exr", "OPEN_EXR", "FLOAT")
    old = bpy.data.images.new("Tiles", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    old.tiles.new(1003)
    old.filepath_raw = str(folder / "old.<UDIM>.exr")
    old.source = "TILED"
    old.reload()
    untouched = (folder / "old.1003.exr").read_bytes()
    assert bake(model="PHONG", name="Tiles", filepath=str(folder / "tiles.exr"), file_depth="FLOAT") == {"FINISHED"}
    image = bpy.data.images["Tiles"]
    assert image.filepath_raw == str(folder / "tiles.<UDIM>.exr")
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted(["old.1001.exr", "old.1003.exr"] + [f"tiles.{t}.exr" for t in [*expected, 1003]])
    assert (folder / "old.1003.exr").read_bytes() == untouched, "the user's files are not changed"
    assert (folder / "tiles.1003.exr").read_bytes() == untouched, "the kept tile is copied as it was"
    for tile, pixels in expected.items():
        np.testing.assert_array_equal(visible(files.read_pixels(folder / f"tiles.{tile}.exr")), visible(pixels))
    assert not image.packed_files


def test_an_8_bit_udim_bake_into_png_tiles(grid, files, tmp_path):
    obj, coords = grid
    expected = reference_tiles(obj, coords, model="PHONG", float_image=False)
    assert bake(model="PHONG", name="Bytes", udim=True, float_image=False, filepath=str(tmp_path / "b.<UDIM>.png")) == {"FINISHED"}
    image = bpy.data.images["Bytes"]
    assert not image.is_float and image.colorspace_settings.name == "sRGB"
    for tile, pixels in expected.items():
        got = files.read_pixels(tmp_path / f"b.{tile}.png")  # decoded; the 8-bit image holds sRGB-encoded values
        linear = np.concatenate([scenes.srgb_decode(pixels[..., :3]), pixels[..., 3:]], axis=-1)
        np.testing.assert_allclose(visible(got), visible(linear), atol=1e-6, err_msg=f"tile {tile}")


def test_the_report_names_the_tiles_baked_and_kept(grid, capfd):
    image = bpy.data.images.new("Mine", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    image.tiles.new(1005)
    capfd.readouterr()
    assert bake(model="PHONG", name="Mine") == {"FINISHED"}
    out = capfd.readouterr().out
    assert "'Mine': 4 UDIM tiles baked (1001, 1002, 1011, 1012); 1 tile kept as they were (1005)" in out


def test_the_memory_check_counts_every_tile(grid, addon_module, monkeypatch):
    """Refused before anything is shaded when the tiles together pass the limit, though one tile would not."""
    memory = importlib.import_module(f"{addon_module.__name__}.addon.targets.memory")
    one = memory.image_bake_bytes(1024 * 1024, [(True, False)], [("OPEN_EXR", "FLOAT")])
    four = memory.image_bake_bytes(1024 * 1024, [(True, False)] * 4, [("OPEN_EXR", "FLOAT")] * 4)
    monkeypatch.setattr(memory, "LIMIT", (one + four) // 2)
    assert bake(model="PHONG", name="One", resolution=1024) == {"FINISHED"}, "one tile's worth fits"
    with pytest.raises(RuntimeError, match="bake of 4 image tiles needs about"):
        bake(model="PHONG", name="Four", resolution=1024, udim=True)
    assert "Four" not in bpy.data.images


def test_uvs_outside_0_1_without_udim_are_named_in_a_warning(grid, capfd):
    capfd.readouterr()
    assert bake(model="PHONG", name="Flat") == {"FINISHED"}
    assert "'Span': UVs reach outside 0–1" in capfd.readouterr().out
    assert bpy.data.images["Flat"].source == "GENERATED"


@pytest.mark.parametrize("past, warned", [(4.4e-8, False), (0.4 / SIZE, False), (0.6 / SIZE, True)])
def test_uvs_past_0_1_by_less_than_half_a_texel_lose_nothing_and_are_not_warned_of(capfd, past, warned):
    """A UV unwrap's rounding (Smart UV Project reaches −4.4e-8) covers no texel centre
    outside the image: only UVs past 0–1 by half a texel or more are named."""
    scenes.sun()
    scenes.camera()
    mesh = bpy.data.meshes.new("Square")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    layer = mesh.uv_layers.new(name="UVMap")
    layer.data.foreach_set("uv", np.array([(-past, -past), (1 + past, -past), (1 + past, 1 + past), (-past, 1 + past)],
                                          np.float32).ravel())
    obj = bpy.data.objects.new("Square", mesh)
    bpy.context.scene.collection.objects.link(obj)
    select_only(obj)
    capfd.readouterr()
    assert bake(model="PHONG", name="Square") == {"FINISHED"}
    assert ("'Square': UVs reach outside 0–1" in capfd.readouterr().out) == warned


def test_udim_into_an_ordinary_image_is_refused_and_writes_nothing(grid, tmp_path):
    image = bpy.data.images.new("Plain", SIZE, SIZE, float_buffer=True)
    image.pixels.foreach_set(np.full(SIZE * SIZE * 4, 0.25, np.float32))
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="not a tiled"):
        bake(model="PHONG", name="Plain", udim=True)
    assert state.snapshot(tmp_path) == before


# --- faults: images and files as they were ---------------------------------------------------


def fail_on_call(n):
    from faults import fail_on_call as fail

    return fail(n)


def test_a_fault_on_the_third_tile_file_leaves_images_and_files_as_they_were(grid, installed, monkeypatch, tmp_path):
    assert bake(model="GOURAUD", name="Tiles", udim=True) == {"FINISHED"}  # packed, from an earlier bake
    folder = tmp_path / "bakes"
    folder.mkdir()
    installed("addon.blender.files").save_pixels(np.full((SIZE, SIZE, 4), 0.5, np.float32), folder / "t.1001.exr")
    files = installed("addon.blender.files")
    injected = fail_on_call(3)(files.save_pixels)
    monkeypatch.setattr(files, "save_pixels", injected)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bake(model="PHONG", name="Tiles", filepath=str(folder / "t.exr"))
    assert injected.calls["count"] == 3
    assert state.snapshot(tmp_path) == before


def test_a_fault_on_an_ordinary_image_after_the_tiled_one_puts_the_tiled_one_back(grid, installed, monkeypatch, tmp_path):
    """Two objects: 'Phong_Span' is tiled already (packed), 'Phong_Other' is ordinary; the
    ordinary one is written after the tiled one and fails."""
    obj, _ = grid
    assert bake(model="GOURAUD", name="Phong_Span", udim=True) == {"FINISHED"}
    other = scenes.uv_sphere("Other", location=(4, 0, 0))
    select_only(obj, other)
    images = installed("addon.blender.images")
    monkeypatch.setattr(images, "write_image", fail_on_call(1)(images.write_image))
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bake(model="PHONG")
    assert state.snapshot(tmp_path) == before
    assert "Phong_Other" not in bpy.data.images


def test_a_file_backed_tiled_image_baked_without_a_path_is_packed_and_its_files_stay(grid, files, tmp_path):
    """The user's tiles on disk (1001 and 1003): the bake packs every tile into the .blend
    (1003 from its file, unchanged) and leaves the files as they were."""
    obj, coords = grid
    expected = reference_tiles(obj, coords, model="PHONG")
    folder = tmp_path / "mine"
    folder.mkdir()
    theirs = scenes.pattern(SIZE, SIZE, seed=3).astype(np.float32)
    files.save_pixels(theirs, folder / "mine.1001.exr", "OPEN_EXR", "FLOAT")
    files.save_pixels(theirs, folder / "mine.1003.exr", "OPEN_EXR", "FLOAT")
    image = bpy.data.images.new("Mine", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    image.tiles.new(1003)
    image.filepath_raw = str(folder / "mine.<UDIM>.exr")
    image.reload()
    before = state.snapshot(folder)
    assert bake(model="PHONG", name="Mine") == {"FINISHED"}
    assert state.snapshot(folder)["files"] == before["files"], "the user's files are not changed"
    assert image.filepath_raw == str(folder / "mine.<UDIM>.exr"), "the image keeps its path (for unpacking)"
    assert sorted(p.tile_number for p in image.packed_files) == sorted([*expected, 1003])
    got = tile_pixels(image, files, tmp_path)
    np.testing.assert_array_equal(got[1003], files.read_pixels(folder / "mine.1003.exr"))
    for tile, pixels in expected.items():
        np.testing.assert_array_equal(visible(got[tile]), visible(pixels), err_msg=f"tile {tile}")


def test_each_tile_is_pi_times_cycles_bake_into_the_same_tiled_image(files, tmp_path):
    """Blender's own UDIM convention: Cycles bakes a tiled target tile by tile (DIFFUSE/DIRECT,
    sun of strength 1: cosθ/π, facts.md); PHONG through the mesh's normals must be π × it
    in every tile, so each UV tile lands in the tile Blender puts it in, the right way up."""
    from cycles_bake import cycles_scene, report

    obj, _ = spanning_grid()
    scenes.cycles_white(obj)
    cycles_scene()
    select_only(obj)
    assert bake(model="PHONG", normal_source="MESH", name="Ours", udim=True, margin=0) == {"FINISHED"}
    ours = tile_pixels(bpy.data.images["Ours"], files, tmp_path)
    # Cycles refuses generated tiles ("Uninitialized image"): its target reads blank tile files.
    for number in ours:
        files.save_pixels(np.zeros((SIZE, SIZE, 4), np.float32), tmp_path / f"blank.{number}.exr", "OPEN_EXR", "FLOAT")
    target = bpy.data.images.new("Cycles", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    for number in sorted(ours)[1:]:
        target.tiles.new(number)
    target.filepath_raw = str(tmp_path / "blank.<UDIM>.exr")
    target.reload()
    material = obj.data.materials[0]
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = target
    material.node_tree.nodes.active = node
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES") == {"FINISHED"}
    target.save(filepath=str(tmp_path / "cycles.<UDIM>.exr"), save_copy=True)
    for number, pixels in ours.items():
        theirs = files.read_pixels(tmp_path / f"cycles.{number}.exr")
        both = (pixels[..., 3] == 1) & (theirs[..., 3] == 1)
        difference = np.abs(pixels[both, :3] - math.pi * theirs[both, :3])
        report(f"UDIM tile {number}: PHONG vs pi x Cycles", difference)
        assert both.sum() > 0.9 * (pixels[..., 3] == 1).sum()
        assert np.median(difference) < 1e-4 and np.percentile(difference, 99) < 1e-3
    bpy.data.images.remove(target)
    material.node_tree.nodes.remove(node)


def test_a_kept_tile_in_another_format_is_converted_into_the_bakes_format(grid, files, tmp_path):
    """The user's EXR tiles, baked to PNG files: tile 1003, which no UV reaches, is written
    as a PNG of the same pixels (within 8-bit sRGB quantisation: half a step at most)."""
    folder = tmp_path / "mine"
    folder.mkdir()
    theirs = scenes.pattern(SIZE, SIZE, seed=5).astype(np.float32)
    for number in (1001, 1003):
        files.save_pixels(theirs, folder / f"mine.{number}.exr", "OPEN_EXR", "FLOAT")
    image = bpy.data.images.new("Mine", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    image.tiles.new(1003)
    image.filepath_raw = str(folder / "mine.<UDIM>.exr")
    image.reload()
    assert bake(model="PHONG", name="Mine", filepath=str(tmp_path / "out" / "baked.png")) == {"FINISHED"}
    assert image.filepath_raw == str(tmp_path / "out" / "baked.<UDIM>.png")
    converted = files.read_pixels(tmp_path / "out" / "baked.1003.png")
    stored = files.file_values(theirs, "PNG", "8")[::-1]  # the bytes a PNG of them holds, bottom row first
    expected = files.decode(stored.astype(np.float32) / 255, "8")
    np.testing.assert_allclose(converted, expected, atol=1e-6)
    assert sorted(t.number for t in image.tiles) == [1001, 1002, 1003, 1011, 1012]


def test_a_fault_while_shading_the_second_tile_writes_nothing(grid, installed, monkeypatch, tmp_path):
    """At 64² each tile is one chunk, 1001's before 1002's: the fault on 1002's leaves the
    user's tiled image and the folder as they were."""""
    image = bpy.data.images.new("Tiles", SIZE, SIZE, alpha=True, float_buffer=True, tiled=True)
    image.tiles.new(1002)
    models = installed("addon.shading.models")
    injected = fail_on_call(2)(models.PhongShader.__call__)
    monkeypatch.setattr(models.PhongShader, "__call__", injected)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bake(model="PHONG", name="Tiles", filepath=str(tmp_path / "t.exr"))
    assert injected.calls["count"] == 2
    assert state.snapshot(tmp_path) == before


def test_undo_and_redo_of_a_new_udim_bake(undo, files, tmp_path):
    scenes.sun()
    scenes.camera()
    obj, _ = spanning_grid()
    select_only(obj)
    undo.baseline()
    assert undo.call(bpy.ops.shading_models.bake, target="IMAGE", resolution=SIZE, name="Tiles", udim=True) == {"FINISHED"}
    baked = tile_pixels(bpy.data.images["Tiles"], files, tmp_path)
    undo.undo()
    assert "Tiles" not in bpy.data.images
    undo.redo()
    again = tile_pixels(bpy.data.images["Tiles"], files, tmp_path)
    assert sorted(again) == sorted(baked)
    for number, pixels in baked.items():
        np.testing.assert_array_equal(visible(again[number]), visible(pixels), err_msg=f"tile {number} after redo")


def test_uvs_in_tile_1002_only_make_an_image_of_that_tile_alone(files, tmp_path):
    scenes.sun()
    scenes.camera()
    obj, coords = spanning_grid()
    obj.data.uv_layers["UVMap"].data.foreach_set("uv", (coords * 0.5 + np.array([1, 0], np.float32)).ravel())
    select_only(obj)
    assert bake(model="PHONG", name="Right", udim=True) == {"FINISHED"}
    image = bpy.data.images["Right"]
    assert [t.number for t in image.tiles] == [1002]
    assert [p.tile_number for p in image.packed_files] == [1002]
    assert (tile_pixels(image, files, tmp_path)[1002][..., 3] > 0).any()


def test_the_preview_material_shows_the_tiled_image(grid):
    obj, _ = grid
    assert bake(model="PHONG", name="Tiles", udim=True, preview_material=True) == {"FINISHED"}
    material = obj.material_slots[0].material
    assert material.name == "Shading Models Preview: Tiles"
    [node] = [n for n in material.node_tree.nodes if n.type == "TEX_IMAGE"]
    assert node.image == bpy.data.images["Tiles"] and node.image.source == "TILED"


@pytest.mark.slow  # starts the launcher
def test_the_command_line_bakes_udim_tiles_into_files_and_saves_the_blend(extension, files, tmp_path):
    """``bin/shading-models FILE bake --target IMAGE --udim --output //t.exr --save``: one file
    a tile, each equal to the same bake done here, and the saved .blend's image reads them."""
    import subprocess

    from launcher import launcher_command

    scenes.sun()
    scenes.camera()
    obj, _ = spanning_grid()
    path = tmp_path / "span.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    select_only(obj)
    assert bake(model="PHONG", name="Here", udim=True) == {"FINISHED"}
    here = tile_pixels(bpy.data.images["Here"], files, tmp_path)
    command, env = launcher_command(extension, [
        str(path), "bake", "--target", "IMAGE", "--model", "PHONG", "--resolution", str(SIZE), "--margin", "2",
        "--udim", "--output", "//t.exr", "--file-depth", "FLOAT", "--save",
    ])
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert "4 UDIM tiles baked (1001, 1002, 1011, 1012)" in done.stdout + done.stderr
    for number, pixels in here.items():
        np.testing.assert_array_equal(visible(files.read_pixels(tmp_path / f"t.{number}.exr")), pixels)
    with bpy.data.libraries.load(str(path)) as (source, target):
        assert "Phong_Span" in source.images
        target.images = ["Phong_Span"]
    image = target.images[0]
    # Appended into this unsaved file, its "//t.<UDIM>.exr" is made absolute.
    assert image.source == "TILED" and image.filepath_raw == str(tmp_path / "t.<UDIM>.exr")
    assert sorted(t.number for t in image.tiles) == sorted(here)


def test_an_8_bit_generated_tile_is_kept_as_blender_generates_it(files, tmp_path):
    """The user's 8-bit tiled image with a colour grid in tile 1001, which no UV reaches (the
    UVs are in 1002): the kept 1001 must hold the pixels Blender generated, which
    Image.pixels gives for tile 1001 (bytes as k/255, sRGB-encoded)."""
    scenes.sun()
    scenes.camera()
    obj, coords = spanning_grid()
    obj.data.uv_layers["UVMap"].data.foreach_set("uv", (coords * 0.5 + np.array([1, 0], np.float32)).ravel())
    select_only(obj)
    image = bpy.data.images.new("Mine", 48, 32, alpha=True, float_buffer=False, tiled=True)
    image.tiles[0].generated_type = "COLOR_GRID"
    generated = scenes.image_pixels("Mine")
    assert len(np.unique(generated.reshape(-1, 4), axis=0)) > 2, "a grid of several colours"
    assert bake(model="PHONG", name="Mine") == {"FINISHED"}
    assert sorted(t.number for t in image.tiles) == [1001, 1002]
    got = tile_pixels(image, files, tmp_path)
    assert got[1001].shape == (32, 48, 4) and got[1002].shape == (SIZE, SIZE, 4)
    expected = np.concatenate([scenes.srgb_decode(generated[..., :3]), generated[..., 3:]], axis=-1)
    np.testing.assert_allclose(got[1001], visible(expected), atol=1e-6)
    np.testing.assert_array_equal(scenes.image_pixels("Mine"), generated, err_msg="Blender shows the same bytes again")


def test_exporting_a_tiled_image_is_refused_rather_than_losing_its_other_tiles(grid, tmp_path, capfd):
    # Export writes one image from Image.pixels, which holds tile 1001 only.
    assert bake(model="PHONG", name="Tiles", udim=True) == {"FINISHED"}
    target = tmp_path / "tiles.exr"
    capfd.readouterr()
    with pytest.raises(RuntimeError, match=r"is tiled \(UDIM tiles 1001, 1002, 1011, 1012\): export writes one image"):
        bpy.ops.shading_models.export_image(image="Tiles", filepath=str(target), format="EXR")
    assert not target.exists()


def test_a_missing_file_of_a_tile_the_bake_writes_anew_does_not_block_it(grid, files, tmp_path):
    # A restart after an output was deleted (batch --skip-done) bakes that tile again; only
    # a tile the bake keeps needs its file.
    obj, coords = grid
    expected = reference_tiles(obj, coords, model="PHONG")
    folder = tmp_path / "bakes"
    folder.mkdir()
    assert bake(model="PHONG", name="Tiles", udim=True, filepath=str(folder / "tiles.exr"), file_depth="FLOAT") == {"FINISHED"}
    (folder / "tiles.1012.exr").unlink()
    assert bake(model="PHONG", name="Tiles", udim=True, filepath=str(folder / "tiles.exr"), file_depth="FLOAT") == {"FINISHED"}
    for tile, pixels in expected.items():
        np.testing.assert_array_equal(visible(files.read_pixels(folder / f"tiles.{tile}.exr")), visible(pixels))


def test_a_tile_token_in_a_folder_name_is_refused_before_anything_is_written(grid, tmp_path):
    template = tmp_path / "<UDIM>" / "tiles.exr"
    with pytest.raises(RuntimeError, match=r"put <UDIM> in the file name"):
        bake(model="PHONG", name="Tiles", udim=True, filepath=str(template))
    assert not any(tmp_path.iterdir()) and "Tiles" not in bpy.data.images


def test_an_8_bit_tiled_image_is_baked_at_its_depth_and_says_so(grid, capfd):
    bpy.data.images.new("Bytes", SIZE, SIZE, alpha=True, float_buffer=False, tiled=True)
    capfd.readouterr()
    assert bake(model="PHONG", name="Bytes", float_image=True) == {"FINISHED"}
    assert "'Bytes' is an 8-bit image: baked at its depth to fit it" in capfd.readouterr().out
    assert not bpy.data.images["Bytes"].is_float
