"""Command-line use (addon/cli/): ``bin/shading-models`` in subprocesses, ``main()`` in-process.

The subprocess tests run the real launcher (the bpy module, the built zip installed into
a throwaway user folder) on .blend files made here, and read what it wrote back: images
through the add-on's OpenImageIO reader, the saved .blend by appending its object. Each
bpy process starts in about a second, so there are few of them.

``blender -b FILE --command shading_models`` needs the Blender application, which the
PyPI module is not; its entry point ``main()`` is tested in this process instead, on the
file this process has open, which is what Blender hands it.
"""

from __future__ import annotations

import importlib
import signal
from pathlib import Path

import bpy
import numpy as np
import pytest

import scenes
from launcher import EXIT_FAILED, EXIT_NO_FILE, EXIT_USAGE, REPO_ROOT, appended_object, make_scene, wait_for

# --- bin/shading-models ----------------------------------------------------------------------


def test_help_lists_every_option_of_the_operator(run, cli):
    done = run("bake", "--help", through_sh=True)  # also runs the launcher's sh part
    assert done.returncode == 0, done.stderr
    for prop in bpy.ops.shading_models.bake.get_rna_type().properties:
        if prop.identifier == "rna_type":
            continue
        option = "--" + cli.COMMANDS["bake"].renames.get(prop.identifier, prop.identifier).replace("_", "-")
        assert option in done.stdout, f"{option} ({prop.identifier}) missing from bake --help"
        if prop.type == "BOOLEAN":
            assert "--no-" + option[2:] in done.stdout
    for text in ("--objects", "--save", "FLAT,GOURAUD,PHONG,FAST_PHONG", "{blend}", "exit codes:"):
        assert text in done.stdout


def test_a_bad_option_exits_2_and_leaves_the_file_alone(run, blend):
    before = blend.read_bytes()
    done = run(str(blend), "bake", "--model", "glossy")
    assert done.returncode == EXIT_USAGE
    assert "argument --model: invalid choice: 'glossy'" in done.stderr
    assert blend.read_bytes() == before


def test_a_missing_file_exits_3(run):
    done = run("missing.blend", "bake")
    assert done.returncode == EXIT_NO_FILE
    assert done.stderr.strip().splitlines()[-1] == "shading-models bake: error: no such file: missing.blend"
    assert "`shading-models bake: error: no such file: missing.blend`" in (REPO_ROOT / "docs" / "batch.md").read_text()


def test_a_vertex_colour_bake_with_save_is_in_the_saved_file_and_a_backup_is_kept(run, blend):
    before = blend.read_bytes()
    done = run(str(blend), "bake", "--objects", "Sphere", "--model", "flat", "--name", "CLI Flat", "--save")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Info: Baked Flat into 'CLI Flat' on 1 object" in done.stdout
    backup = blend.with_name("scene.blend1")
    assert backup.read_bytes() == before  # Blender's own backup of the previous file
    sphere = appended_object(blend, "Sphere")
    attribute = sphere.data.color_attributes["CLI Flat"]
    assert attribute.domain == "CORNER" and attribute.data_type == "FLOAT_COLOR"
    colors = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", colors)
    rgb = colors.reshape(-1, 4)[:, :3]
    assert np.isfinite(rgb).all() and rgb.max() > 0.1 and len(np.unique(rgb.round(4), axis=0)) > 10


def test_without_save_the_file_is_byte_identical(run, blend):
    before = blend.read_bytes()
    done = run(str(blend), "normals", "--weighting", "AREA")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Info: Recomputed normals of 1 mesh" in done.stdout and "area weighting" in done.stdout
    assert blend.read_bytes() == before
    assert not blend.with_name("scene.blend1").exists()


def test_an_image_bake_writes_the_output_file_relative_to_the_blend(run, blend, tmp_path, addon_module):
    out = tmp_path / "elsewhere"
    out.mkdir()
    done = run(
        str(blend), "bake", "--model", "Phong", "--target", "image", "--resolution", "64", "--margin", "2",
        "--output", "//bakes/{object}_{model}.exr",
    )
    assert done.returncode == 0, done.stdout + done.stderr
    written = tmp_path / "bakes" / "Sphere_phong.exr"  # the folder did not exist: created, and said
    assert written.is_file(), done.stdout
    assert f"Created folder {tmp_path / 'bakes'}" in done.stdout
    files = importlib.import_module(addon_module.__name__ + ".addon.blender.files")
    pixels = files.read_pixels(written)
    assert pixels.shape == (64, 64, 4)
    # A UV sphere's UVs fill the square but for the notches between its pole triangles,
    # which a margin of 2 in Blender's diamond leaves partly empty (its square filled them).
    alpha = pixels[..., 3]
    assert set(np.unique(alpha)) <= {0.0, 1.0} and (alpha == 1).mean() > 0.95, (alpha == 1).mean()
    rgb = pixels[..., :3]
    assert np.isfinite(rgb).all() and rgb.max() > 0.2 and rgb.min() < rgb.max() / 4  # lit and shaded sides
    assert not blend.with_name("scene.blend1").exists()


def test_an_image_bake_saved_without_a_file_reopens_with_the_bake_and_export_finds_it(run, blend, tmp_path, addon_module):
    """Issue 8, case 3: the bake lives only in the .blend; saving packs it; a later export finds it."""
    done = run(str(blend), "bake", "--model", "Phong", "--target", "image", "--resolution", "64", "--save")
    assert done.returncode == 0, done.stdout + done.stderr
    with bpy.data.libraries.load(str(blend)) as (source, target):
        assert "Phong_Sphere" in source.images
        target.images = ["Phong_Sphere"]
    image = target.images[0]
    assert image.packed_file is not None, "the bake is packed into the saved .blend"
    stored = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(stored)
    assert stored.reshape(-1, 4)[:, :3].max() > 0.2, "the reopened image holds the bake, not black"
    done = run(str(blend), "export", "--image", "Phong_Sphere", "--format", "EXR", "--output", str(tmp_path / "out" / "phong.exr"))
    assert done.returncode == 0, done.stdout + done.stderr
    files = importlib.import_module(addon_module.__name__ + ".addon.blender.files")
    exported = files.read_pixels(tmp_path / "out" / "phong.exr")
    np.testing.assert_allclose(exported.reshape(-1, 4), stored.reshape(-1, 4), atol=1e-3)  # EXR half; both rows from the bottom


def test_batch_keeps_going_past_a_missing_file_prints_a_summary_and_exits_1(run, blend, tmp_path):
    done = run(
        "batch", "--jobs", "2", "bake", "--target", "IMAGE", "--resolution", "64",
        "--output", "//bakes/{blend}_{model}.png", str(blend), "missing.blend",
    )
    assert done.returncode == EXIT_FAILED, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    progress = [line for line in lines if line.startswith(("[1/2]", "[2/2]"))]
    assert len(progress) == 2
    assert any("missing.blend: FAILED (exit 3)" in line and "no such file" in line for line in progress)
    assert any(f"{blend}: ok" in line for line in progress)
    summary = lines[lines.index("Summary: bake on 2 files"):]
    assert any(row.split()[:3] == [str(blend), "ok", "0"] for row in summary)
    assert any(row.split()[:3] == ["missing.blend", "FAILED", "3"] for row in summary)
    assert summary[-1] == "1 ok, 1 failed"
    assert "1 of 2 files failed" in done.stderr
    assert (tmp_path / "bakes" / "scene_gouraud.png").is_file()  # {blend} filled in by the CLI


def test_the_launcher_removes_its_user_folder_when_it_ends(start, run, blend, tmp_path):
    # opens and saves (bpy 4.5's hard exit); a slow start, so the folder is seen however loaded the machine
    process, tmpdir = start(str(blend), "bake", "--model", "flat", "--save", slow_start=True)
    seen = wait_for(lambda: any(tmpdir.glob("shading-models-cli-*")), process)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, out + err
    assert seen, "no shading-models-cli-* user folder appeared under $TMPDIR while the launcher ran"
    assert sorted(p.name for p in tmpdir.iterdir()) == []  # nor Blender's own blender_* session folder
    done = run("missing.blend", "bake", tmpdir=tmpdir)  # a failure leaves the same way
    assert done.returncode == EXIT_NO_FILE, done.stderr
    assert sorted(p.name for p in tmpdir.iterdir()) == []


def test_sigterm_mid_run_removes_the_user_folder(start, blend):
    process, tmpdir = start(str(blend), "bake", "--target", "image", "--resolution", "4096", "--margin", "0",
                            "--output", "//big.exr")
    # Once the extension is being unpacked into the user folder, bpy has started.
    installed = "shading-models-cli-*/extensions/user_default/shading_models/addon/cli"
    if not wait_for(lambda: any(tmpdir.glob(installed)), process):
        pytest.fail("the launcher ended before it installed the extension: " + "".join(process.communicate()))
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    assert process.returncode == -signal.SIGTERM, out + err  # it still dies of the signal
    assert sorted(p.name for p in tmpdir.iterdir()) == []


# --- main(), as Blender's --command calls it -----------------------------------------------------


def test_the_command_is_registered_with_blender(cli):
    assert cli.COMMAND_ID.isidentifier() and cli._handle is not None


def test_main_bakes_the_open_file_and_restores_the_selection(cli, tmp_path):
    blend = make_scene(tmp_path / "open.blend", keep_open=True)
    selected = {o.name for o in bpy.context.selected_objects}
    active = bpy.context.view_layer.objects.active.name
    before = blend.read_bytes()
    assert cli.main(["bake", "--model", "GOURAUD", "--name", "From Main", "--color-type", "byte_color"]) == 0
    attribute = bpy.data.objects["Sphere"].data.color_attributes["From Main"]
    assert attribute.data_type == "BYTE_COLOR"
    assert {o.name for o in bpy.context.selected_objects} == selected
    assert bpy.context.view_layer.objects.active.name == active
    assert blend.read_bytes() == before


def test_main_turns_operator_errors_into_one_line_and_exit_1(cli, tmp_path, capsys):
    make_scene(tmp_path / "errors.blend", keep_open=True)
    assert cli.main(["bake", "--target", "image", "--uv-map", "Nope"]) == EXIT_FAILED
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "shading_models bake: error: 'Sphere' has no UV map 'Nope' (it has: UVMap)"
    )
    assert cli.main(["normals", "--objects", "Torus"]) == EXIT_FAILED
    assert "no object 'Torus' in the view layer 'ViewLayer' of scene 'Scene' (mesh objects: Sphere)" in capsys.readouterr().err


def test_main_refuses_usage_errors_and_an_unsaved_file(cli, capsys):
    scenes.uv_sphere()
    assert cli.main(["bake", "--resolution", "10"]) == EXIT_USAGE
    assert "argument --resolution: 10 is outside the range: 64–16384" in capsys.readouterr().err
    assert cli.main(["bake", "--fast-phong-tolerance", "-1"]) == EXIT_USAGE
    assert "argument --fast-phong-tolerance: -1 is outside the range: 0 or more" in capsys.readouterr().err
    assert cli.main(["bake", "--help"]) == 0
    assert "(default: 0.00392157)" in capsys.readouterr().out
    assert cli.main(["normals", "--bogus"]) == EXIT_USAGE
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err
    assert cli.main(["bake"]) == EXIT_NO_FILE  # nothing was loaded from disk
    assert "no .blend file is open" in capsys.readouterr().err
    assert cli.main(["batch", "bake", "a.blend"]) == EXIT_USAGE  # the bpy module has no binary to start
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in ("bake", "normals", "batch", "exit codes:"))
    assert cli.main(["normals", "--help"]) == 0
    assert "--weighting {UNIFORM,AREA,ANGLE}" in capsys.readouterr().out


def test_batch_takes_the_trailing_blend_files_or_those_after_a_double_dash(cli):
    assert cli.split_files(["--objects", "A", "B", "x.blend", "y.BLEND"]) == (["--objects", "A", "B"], ["x.blend", "y.BLEND"])
    assert cli.split_files(["--objects", "odd.blend", "--", "x.blend"]) == (["--objects", "odd.blend"], ["x.blend"])
    assert cli.split_files(["--model", "flat"]) == (["--model", "flat"], [])


def test_preview_writes_the_sheet_and_export_writes_cmyk(run, tmp_path, addon_module):
    sphere = scenes.uv_sphere("Sphere", segments=16, rings=8)
    scenes.sun((0.3, -0.4, 1.0))
    scenes.camera()
    red = bpy.data.images.new("Red", 16, 16)
    red.generated_color = (1.0, 0.0, 0.0, 1.0)  # a generated image is kept in the .blend by its recipe
    red.use_fake_user = True  # an image nothing uses is not saved otherwise
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    assert sphere.name == "Sphere"
    done = run(str(path), "preview", "--resolution", "64", "--extras", "difference", "mach-bands", "--output", "//out/sheet.png")
    assert done.returncode == 0, done.stdout + done.stderr
    files = importlib.import_module(addon_module.__name__ + ".addon.blender.files")
    sheet = files.read_pixels(tmp_path / "out" / "sheet.png")
    assert sheet.shape[1] > 6 * 64 and sheet[..., 3].max() == 1.0  # six tiles in one row
    done = run(str(path), "export", "--image", "Red", "--format", "tiff_cmyk", "--output", "//out/red.tif")
    assert done.returncode == 0, done.stdout + done.stderr
    inks = files.read_cmyk(tmp_path / "out" / "red.tif")
    np.testing.assert_allclose(inks.reshape(-1, 4).mean(axis=0), [0, 1, 1, 0], atol=1 / 255)


def test_every_module_of_the_cli_package_is_installed_and_imports(cli):
    installed = Path(cli.__file__).parent
    assert installed != REPO_ROOT / "addon" / "cli"  # the zip's copy, not the sources
    names = sorted(p.stem for p in installed.glob("*.py"))
    assert names == sorted(p.stem for p in (REPO_ROOT / "addon" / "cli").glob("*.py"))
    for name in names:
        if name == "__init__":
            continue
        module = importlib.import_module(f"{cli.__name__}.{name}")
        assert Path(module.__file__).parent == installed
    for name in cli.__all__:  # what bin/shading-models, the root __init__ and these tests use
        assert callable(getattr(cli, name)) or name in ("COMMANDS", "COMMAND_ID"), name
    assert set(cli.COMMANDS) == {"bake", "normals", "preview", "export"}
