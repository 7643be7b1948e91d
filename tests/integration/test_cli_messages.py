"""Messages that say what happened (issue 26, item 11): options given twice, more threads than
cores, an export whose extension does not fit its format, paths Blender would cut short,
and a local ``openjd run``, which stops at the first failed task.

Every run is the real launcher (or openjd) in a subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

import scenes
from launcher import LAUNCHER, REPO_ROOT, appended_object, launcher_command, make_scene

EXIT_USAGE, EXIT_NO_FILE = 2, 3


def test_objects_given_twice_and_too_many_threads_are_said_and_baked(run, tmp_path):
    """``--objects A --objects B`` baked B only, without a word; ``--threads 100000`` failed
    with "bake fewer objects at once"."""
    scenes.cube("Box", location=(3, 0, 0))
    path = make_scene(tmp_path / "two.blend")
    done = run(str(path), "bake", "--objects", "Sphere", "--objects", "Box", "--threads", "100000", "--name", "Both",
               "--save")
    assert done.returncode == 0, done.stdout + done.stderr
    cores = os.cpu_count()
    assert (f"Warning: --threads 100000 is more than the {cores} cores here: the bake uses {cores} (the result is "
            "the same on any number)") in done.stdout
    assert "Info: Baked Gouraud into 'Both' on 2 objects" in done.stdout
    for name in ("Sphere", "Box"):
        assert "Both" in appended_object(path, name).data.color_attributes


@pytest.mark.slow
def test_a_bake_output_with_no_image_extension_is_refused_before_the_file_and_stops_a_batch(run, tmp_path):
    """``bake --output //o/{blend}.jpg`` opened every file and failed each (exit 1): a batch
    of 1,000 files started 1,000 Blenders for one typo (a stranger's pass). It is a usage
    error now, before the file is opened, and the batch's first worker ends it."""
    first = make_scene(tmp_path / "a.blend")
    second = make_scene(tmp_path / "b.blend")
    done = run(str(first), "bake", "--target", "image", "--resolution", "64", "--output", "//o/{blend}.jpg")
    assert done.returncode == EXIT_USAGE, done.stdout + done.stderr
    assert "--output ends in '.jpg', which names no image format: end it in .exr, .png, .tif, .tiff" in done.stderr
    assert "Read blend" not in done.stdout
    done = run("batch", "bake", "--target", "image", "--resolution", "64", "--output", "//o/{blend}.jpg",
               str(first), str(second))
    assert done.returncode == EXIT_USAGE, done.stdout + done.stderr
    assert "which names no image format" in done.stdout + done.stderr
    assert not (tmp_path / "o").exists()


def test_an_export_that_does_not_fit_its_format_and_paths_blender_would_cut_are_refused_first(run, tmp_path):
    """An export to .tif without --format said "use .png" only after opening each file; a
    .blend path or an --output over 1024 bytes was cut short (another file opened, an
    image whose path the .blend keeps cut)."""
    red = bpy.data.images.new("Red", 4, 4)
    red.use_fake_user = True
    path = make_scene(tmp_path / "a.blend")
    done = run(str(path), "export", "--verbose", "--image", "Red", "--output", "//red.tif")
    assert done.returncode == EXIT_USAGE, done.stdout + done.stderr
    assert done.stderr.strip() == ("shading-models export: error: --output //red.tif does not fit --format PNG (the "
                                   "default): give --format TIFF or TIFF_CMYK, or end the name in .png")
    assert "Read blend" not in done.stdout  # refused before the file was opened
    deep = tmp_path.joinpath(*["d" * 200] * 5)
    deep.mkdir(parents=True)
    (deep / "a.blend").write_bytes(path.read_bytes())
    done = run(str(deep / "a.blend"), "bake", "--model", "flat")
    assert done.returncode == EXIT_NO_FILE, done.stdout + done.stderr
    assert "bytes long as an absolute path, more than Blender's 1023: move it to a shorter path" in done.stderr
    done = run(str(path), "bake", "--target", "image", "--resolution", "64", "--output", str(deep / "x.png"))
    assert done.returncode == EXIT_USAGE, done.stdout + done.stderr
    assert "more than Blender's 1023: choose a shorter path" in done.stderr
    assert not (deep / "x.png").exists() and not list(tmp_path.glob("*.blend1"))


@pytest.mark.slow
def test_openjd_run_stops_at_the_first_failed_task_as_farm_md_says(extension, tmp_path):
    """A local ``openjd run`` stops at the first failed task (a farm runs them all):
    docs/farm.md says so and gives the loop that runs every file, which this runs."""
    good = make_scene(tmp_path / "good.blend")
    broken = tmp_path / "broken.blend"
    broken.write_bytes(b"not a blend file")
    _, env = launcher_command(extension, [])
    openjd = Path(sys.executable).parent / "openjd"
    template = REPO_ROOT / "farm" / "openjd" / "bake.yaml"
    files = json.dumps([str(broken), str(good)])
    common = ["-p", f"ShadingModels={LAUNCHER}", "-p", "Options=--model flat --name Farm", "-p", "Save=yes"]
    done = subprocess.run([str(openjd), "run", str(template), "-p", f"BlendFiles={files}", *common], env=env,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode != 0 and "Info: Baked" not in done.stdout, done.stdout + done.stderr
    assert not (tmp_path / "good.blend1").exists()  # never run
    docs = (REPO_ROOT / "docs" / "farm.md").read_text()
    assert "stops at the first failed task" in docs and "--task-param BlendFile=" in docs
    for path in (broken, good):  # the loop farm.md gives
        subprocess.run([str(openjd), "run", str(template), "-p", f"BlendFiles={files}", *common,
                        "--task-param", f"BlendFile={path}"], env=env, capture_output=True, text=True, timeout=300,
                       check=False)
    assert "Farm" in appended_object(good, "Sphere").data.color_attributes
