"""``batch --skip-done`` that cannot be fooled (issue 26, item 4; issue 22, item 9): what a
command read (the .blend, its textures) and wrote is compared by content, not by size or
clock; one record per command, so a ``normals`` then ``bake`` pipeline restarts skipping
both; a manifest of the wrong shape or one that cannot be written is no crash and no secret.

Every run is the real launcher in a subprocess (docs/farm.md).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import bpy
import numpy as np
import pytest

import scenes
from launcher import make_scene, sitecustomize


def clock_ahead(tmp_path: Path) -> Path:
    """A ``sitecustomize`` that sets this Python's clock an hour ahead: a batch machine whose
    clock runs ahead of the file server's."""
    return sitecustomize(tmp_path, "clock_ahead", "import time\n_time_ns, _time = time.time_ns, time.time\n"
                         "time.time_ns = lambda: _time_ns() + 3600 * 10**9\ntime.time = lambda: _time() + 3600\n")


def edit_in_place(path: Path, offset: int) -> None:
    """Change one byte of ``path``, keeping its size and modification time."""
    status = path.stat()
    data = bytearray(path.read_bytes())
    data[offset] = (data[offset] + 1) % 256
    path.write_bytes(bytes(data))
    os.utime(path, ns=(status.st_atime_ns, status.st_mtime_ns))


@pytest.mark.slow
def test_a_pipeline_restarts_skipping_what_is_done_and_reruns_what_changed(run, tmp_path, monkeypatch):
    """``normals --save`` then ``bake --save`` skip both on a restart (before: one manifest,
    so normals always ran again), also after the bake ran again; a texture the material
    reads that changed, or a same-size edit of the .blend under its old modification time,
    makes the command that read it run again; from a machine whose clock is ahead of the
    storage's the outputs are recorded (before: never, so a deleted bake stayed "done")."""
    texture = scenes.image("Wood", scenes.pattern(8, 8, seed=1), kind="FILE", folder=tmp_path)
    sphere = scenes.uv_sphere("Sphere", segments=16, rings=8)
    sphere.data.materials.append(scenes.textured_material("Wooden", texture, kd=0.8))
    scenes.sun()
    scenes.camera()
    # Uncompressed (the CLI's saves keep that), so that an edit in place can keep it readable.
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "p.blend"), copy=True, compress=False)
    monkeypatch.setenv("PYTHONPATH", str(clock_ahead(tmp_path)))
    normals = ["normals", "--weighting", "AREA", "--save"]
    bake = ["bake", "--model", "flat", "--save"]
    image = ["bake", "--target", "image", "--resolution", "64", "--output", "//out/{blend}_{object}.png"]

    def batch(*args: str, skipped: bool) -> None:
        done = run("batch", "--verbose", *args, "p.blend")
        assert done.returncode == 0, done.stdout + done.stderr
        assert ("[1/1] p.blend: skipped: done already" in done.stdout) == skipped, (args, done.stdout + done.stderr)

    for step in (normals, bake, image):
        batch(*step, skipped=False)
    for step in (normals, bake, image):
        batch("--skip-done", *step, skipped=True)
    (tmp_path / "out" / "p_Sphere.png").unlink()
    batch("--skip-done", *image, skipped=False)
    assert (tmp_path / "out" / "p_Sphere.png").is_file()
    scenes.image("Wood", scenes.pattern(8, 8, seed=2), kind="FILE", folder=tmp_path)  # the texture repainted
    batch("--skip-done", *bake, skipped=False)
    batch("--skip-done", *normals, skipped=True)  # the bakes after it changed the .blend: recorded saves
    blend = tmp_path / "p.blend"
    edit_in_place(blend, offset=blend.read_bytes().index(b"OBSphere") + 7)  # 'Spherf': same size, same mtime
    batch("--skip-done", *normals, skipped=False)


def test_a_manifest_of_another_shape_is_none_and_one_that_cannot_be_written_is_said(run, tmp_path):
    """A manifest of the right version and the wrong shape crashed the whole batch; a manifest
    that could not be written was said only with --verbose; an output replaced under its old
    size and modification time counted as done."""
    first = make_scene(tmp_path / "a.blend")
    (tmp_path / "b.blend").write_bytes(first.read_bytes())
    status = first.stat()
    bake = ["bake", "--target", "image", "--resolution", "64", "--output", "//out/{blend}_{object}.png"]
    (tmp_path / "a.blend.shading-models.json").write_text(json.dumps({
        "version": 1, "argv": bake, "blend": [status.st_size, status.st_mtime_ns], "outputs": ["no", "dict"]}))
    (tmp_path / "b.blend.shading-models.json").mkdir()  # cannot be written: a folder has its name
    done = run("batch", "--skip-done", "--jobs", "2", *bake, "a.blend", "b.blend")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    line = next(line for line in done.stdout.splitlines() if line.startswith("[") and "b.blend" in line)
    assert ": ok, " in line and ("cannot write the manifest (b.blend.shading-models.json: Is a directory): "
                                 "--skip-done will run the file again") in line, done.stdout
    row = next(line for line in done.stdout.splitlines() if line.startswith("  b.blend "))
    assert "cannot write the manifest" in row, row
    output = tmp_path / "out" / "a_Sphere.png"
    pixels = np.asarray(bytearray(output.read_bytes()))
    edit_in_place(output, offset=len(pixels) // 2)  # a same-size file under the old modification time
    again = run("batch", "--skip-done", *bake, "a.blend")
    assert "skipped" not in again.stdout and "1 ok" in again.stdout, again.stdout + again.stderr
