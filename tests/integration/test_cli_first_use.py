"""The command line as a new user meets it (issue 11): options of another target, a bake that
saves nothing, the file after the command, short usage errors, ranges in --help, messages
that name objects, a light in --objects, and progress lines only when asked for.

``main()`` runs in this process on the file it has open (as Blender hands it over); one
test runs the launcher, whose argument order ``main()`` does not see.
"""

from __future__ import annotations

import re

import bpy
import pytest

import scenes
from launcher import EXIT_FAILED, EXIT_USAGE, REPO_ROOT, make_scene


@pytest.fixture
def open_scene(tmp_path):
    """The test scene, open as ``scene.blend`` (a sphere, a sun, a camera), and its bytes."""
    path = make_scene(tmp_path / "scene.blend", keep_open=True)
    return path, path.read_bytes()


def test_an_option_of_the_other_target_is_a_usage_error(cli, open_scene, capsys):
    path, before = open_scene
    assert cli.main(["bake", "--resolution", "256", "--margin", "4"]) == EXIT_USAGE
    assert capsys.readouterr().err.strip() == (
        "shading_models bake: error: --resolution, --margin only apply to --target IMAGE "
        "(this bake's target is VERTEX_COLORS, the default)"
    )
    assert cli.main(["bake", "--target", "image", "--color-type", "byte_color"]) == EXIT_USAGE
    assert capsys.readouterr().err.strip() == (
        "shading_models bake: error: --color-type only applies to --target VERTEX_COLORS (this bake's target is IMAGE)"
    )
    assert cli.main(["bake", "--output", "//x.png"]) == EXIT_USAGE
    assert "--output only applies to --target IMAGE" in capsys.readouterr().err
    assert "Sphere" in bpy.data.objects and not bpy.data.objects["Sphere"].data.color_attributes  # nothing baked
    assert path.read_bytes() == before
    # Options every target reads go with either.
    assert cli.main(["bake", "--target", "image", "--resolution", "64", "--preview-material", "--name", "Both"]) == 0
    assert "Both" in bpy.data.images


def test_a_bake_that_writes_nothing_to_disk_says_so_at_the_end(cli, open_scene, tmp_path, capsys):
    path, before = open_scene
    assert cli.main(["bake", "--model", "flat"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "Warning: nothing saved: add --save or --output"
    assert cli.main(["normals"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "Warning: nothing saved: add --save"
    assert path.read_bytes() == before
    out = tmp_path / "bake.png"
    assert cli.main(["bake", "--target", "image", "--resolution", "64", "--output", str(out)]) == 0
    assert "nothing saved" not in capsys.readouterr().out and out.is_file()
    assert cli.main(["bake", "--model", "flat", "--save"]) == 0
    assert "nothing saved" not in capsys.readouterr().out and path.read_bytes() != before


def test_the_command_before_the_file_says_give_the_file_first(run, tmp_path):
    make_scene(tmp_path / "scene.blend")
    done = run("bake", "scene.blend", "--model", "flat")
    assert done.returncode == EXIT_USAGE
    assert done.stderr.strip() == "shading-models: error: give the .blend file first: shading-models scene.blend bake …"
    assert "unrecognized" not in done.stderr


def test_a_command_option_before_the_batch_command_says_where_it_goes(run, tmp_path):
    make_scene(tmp_path / "a.blend")
    done = run("batch", "--jobs", "2", "--threads", "2", "bake", "a.blend")
    assert done.returncode == EXIT_USAGE
    assert ("shading-models batch: error: --threads is not an option of batch: give the command's options after "
            "the command (batch [--jobs N] COMMAND --threads … FILE.blend …)") in done.stderr
    assert "invalid choice" not in done.stderr
    assert run("batch", "--jobs=1", "--json", "bake", "a.blend").returncode == 0  # batch options still parse


def test_a_usage_error_is_three_lines_not_the_usage_block(cli, open_scene, capsys):
    assert cli.main(["bake", "--model", "nope"]) == EXIT_USAGE
    lines = capsys.readouterr().err.strip().splitlines()
    prog = "blender -b FILE.blend --command shading_models bake"
    assert lines == [
        f"usage: {prog} [options]",
        f"{prog}: error: argument --model: invalid choice: 'nope' (choose from 'FLAT', 'GOURAUD', 'PHONG', "
        "'FAST_PHONG')",
        f"{prog} --help for more",
    ]
    assert cli.main(["bake", "--resolution", "10"]) == EXIT_USAGE
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_help_shows_every_number_s_range_and_names_every_command(cli, capsys):
    assert cli.main(["bake", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "--resolution RESOLUTION Width and height of the image. Range: 64–16384. (default: 1024)" in text
    assert "--margin MARGIN" in text and "Range: 0–1024." in text
    props = cli.COMMANDS["bake"].properties()
    numbers = [p for p in props if p.type in ("INT", "FLOAT") and not getattr(p, "array_length", 0)]
    assert numbers and text.count("Range: ") + text.count("Any number.") == len(numbers)
    assert cli.main(["--help"]) == 0
    top = " ".join(capsys.readouterr().out.split())
    for name in (*cli.COMMANDS, "batch"):
        assert re.search(rf"\b{name}\b", top.split("positional arguments:")[0]), f"{name} not in the description"
        assert f" {name} " in top.split("positional arguments:")[1]


def test_messages_name_the_object_not_its_mesh(cli, open_scene, capsys):
    no_uv = bpy.data.objects.new("NoUV", bpy.data.meshes.new("Cube"))
    no_uv.data.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    bpy.context.scene.collection.objects.link(no_uv)
    bpy.context.view_layer.update()  # the view layer lists it (as in a file that was opened)
    assert cli.main(["bake", "--objects", "NoUV", "--target", "image", "--resolution", "64"]) == EXIT_FAILED
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "shading_models bake: error: 'NoUV' has no UV map: unwrap it (UV → Unwrap) or bake to a colour attribute"
    )
    assert cli.main(["bake", "--objects", "NoUV", "--target", "image", "--uv-map", "UVMap"]) == EXIT_FAILED
    assert "'NoUV' has no UV map 'UVMap' (it has: none)" in capsys.readouterr().err


def test_objects_that_are_not_meshes_are_named(cli, open_scene, capsys):
    lamp = scenes.point_light((0, 0, 3), name="Lamp")
    bpy.context.view_layer.update()
    assert lamp.type == "LIGHT"
    assert cli.main(["bake", "--objects", "Lamp"]) == EXIT_FAILED
    assert capsys.readouterr().err.strip() == "shading_models bake: error: 'Lamp' is a light, not a mesh"
    assert cli.main(["bake", "--objects", "Lamp", "Sphere", "--name", "Mixed"]) == 0
    assert "Warning: skipped objects that are not meshes: 'Lamp' is a light" in capsys.readouterr().out
    assert "Mixed" in bpy.data.objects["Sphere"].data.color_attributes


def test_progress_lines_only_when_asked_for(cli, open_scene, capsys, monkeypatch):
    monkeypatch.delenv("SHADING_MODELS_PROGRESS", raising=False)
    assert cli.main(["bake", "--model", "flat", "--name", "Loud"]) == 0
    assert any(line.startswith("Shading Models: ") for line in capsys.readouterr().out.splitlines())
    assert cli.main(["bake", "--model", "flat", "--name", "Quiet", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "Shading Models: " not in out and "Info: Baked Flat into 'Quiet'" in out
    # The Python API: no per-object or percentage lines, unless the variable asks for them.
    scenes.select_only(bpy.data.objects["Sphere"])
    assert bpy.ops.shading_models.bake(model="PHONG", name="Api") == {"FINISHED"}
    assert "Shading Models: " not in capsys.readouterr().out
    monkeypatch.setenv("SHADING_MODELS_PROGRESS", "1")
    assert bpy.ops.shading_models.bake(model="PHONG", name="Api asked") == {"FINISHED"}
    assert "Shading Models: colour attribute, 100 %" in capsys.readouterr().out


def test_the_docs_quote_the_progress_lines_and_errors_as_the_program_prints_them(cli, open_scene, capsys):
    """Issue 25: docs/batch.md described the progress line three ways ("baking 1/2 'Suzanne'"
    among them, which nothing prints), --quiet's help a fourth, and quoted errors unlike the
    program ("outside 64–16384"). Every quote is checked against what this run prints."""
    printed = []
    for argv in (["bake", "--model", "flat"], ["bake", "--target", "image", "--resolution", "64"], ["normals"]):
        assert cli.main(argv) == 0
        printed += [line for line in capsys.readouterr().out.splitlines() if line.startswith("Shading Models: ")]
    shapes = {re.sub(r"'[^']+'", "'[^']+'", re.sub(r"\d+", r"\\d+", re.escape(line))) for line in printed}
    docs = " ".join((REPO_ROOT / "docs" / "batch.md").read_text().split())  # lines unwrapped
    assert cli.main(["bake", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    quiet = re.search(r"--quiet, -q no progress lines \((Shading Models: [^)]*)\)", help_text)
    quoted = [*re.findall(r"`(Shading Models: [^`]*)`", docs), quiet.group(1)]
    assert len(quoted) >= 4 and printed
    for quote in quoted:
        assert any(re.fullmatch(shape, quote) for shape in shapes), f"{quote!r} is not what the program prints"
    assert cli.main(["bake", "--resolution", "10"]) == EXIT_USAGE
    said = capsys.readouterr().err.splitlines()[1].split(": error: ", 1)[1]
    assert said == "argument --resolution: 10 is outside the range: 64–16384" and f"`{said}`" in docs
