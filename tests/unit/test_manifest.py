"""The batch's manifest (addon/cli/manifest.py): what ``--skip-done`` and a retried farm task
read. No bpy: the batch parent reads it without Blender. Content, never clocks: each check
below keeps the sizes and modification times and changes the bytes, or the reverse."""

import hashlib
import json
import os

from addon.cli import manifest

ARGV = ["bake", "--model", "flat", "--save"]
NORMALS = ["normals", "--save"]


def _library(tmp_path):
    blend = tmp_path / "a.blend"
    blend.write_bytes(b"BLENDER-v405 stand-in")
    out = tmp_path / "out.png"
    out.write_bytes(b"png")
    return str(blend), str(out)


def _save(blend: str, content: bytes) -> list:
    """What a command's --save leaves, and its digest."""
    with open(blend, "wb") as stream:
        stream.write(content)
    return manifest.digest(blend)


def _same_size_and_time(path: str, content: bytes) -> None:
    status = os.stat(path)
    assert len(content) == status.st_size
    with open(path, "wb") as stream:
        stream.write(content)
    os.utime(path, ns=(status.st_atime_ns, status.st_mtime_ns))


def test_a_finished_file_is_done_for_the_same_options_only(tmp_path):
    blend, out = _library(tmp_path)
    assert manifest.why_not_done(blend, ARGV) == "no record of this command line"
    state = manifest.digest(blend)
    path = manifest.write(blend, "run-1", ARGV, ["Sphere"], state, state, {}, [out])
    assert path == blend + ".shading-models.json" and os.path.isfile(path)
    assert [p.name for p in tmp_path.iterdir() if ".tmp-" in p.name] == []  # written beside, then renamed
    assert manifest.why_not_done(blend, ARGV) is None
    assert manifest.why_not_done(blend, [*ARGV, "--margin", "2"]) is not None
    assert manifest.why_not_done(blend, ["normals"]) is not None
    record = manifest.find(blend, ARGV)
    assert record["objects"] == ["Sphere"] and list(record["outputs"]) == [out]
    assert record["outputs"][out] == [3, hashlib.sha256(b"png").hexdigest()]  # size and content


def test_content_decides_not_size_or_time(tmp_path):
    """A same-size edit under the old modification time makes the file run again; a file
    rewritten with the same bytes later (its mtime moved) does not."""
    blend, out = _library(tmp_path)
    state = manifest.digest(blend)
    manifest.write(blend, "run-1", ARGV, [], state, state, {}, [out])
    later = os.stat(out).st_mtime_ns + 10**12
    os.utime(out, ns=(later, later))  # rewritten later, same bytes: still done
    assert manifest.why_not_done(blend, ARGV) is None
    _same_size_and_time(out, b"PNG")
    assert manifest.why_not_done(blend, ARGV) == f"{out} is missing or changed since"
    _same_size_and_time(out, b"png")
    assert manifest.why_not_done(blend, ARGV) is None
    _same_size_and_time(blend, b"BLENDER-v405 stand-In")
    assert manifest.why_not_done(blend, ARGV) == "a.blend changed since"
    _same_size_and_time(blend, b"BLENDER-v405 stand-in")
    os.remove(out)
    assert manifest.why_not_done(blend, ARGV) == f"{out} is missing or changed since"


def test_an_input_that_changed_or_appeared_makes_the_file_run_again(tmp_path):
    blend, _ = _library(tmp_path)
    texture, missing = tmp_path / "wood.png", tmp_path / "gone.png"
    texture.write_bytes(b"wood")
    state = manifest.digest(blend)
    inputs = {str(texture): manifest.digest(str(texture)), str(missing): None}
    manifest.write(blend, "run-1", ARGV, [], state, state, inputs, [])
    assert manifest.why_not_done(blend, ARGV) is None
    _same_size_and_time(str(texture), b"WOOD")
    assert manifest.why_not_done(blend, ARGV) == f"{texture}, which it reads, changed since"
    _same_size_and_time(str(texture), b"wood")
    missing.write_bytes(b"here now")
    assert manifest.why_not_done(blend, ARGV) == f"{missing}, which it reads, changed since"


def test_a_pipeline_of_saves_keeps_every_step_done(tmp_path):
    """normals --save, then bake --save, then the bake again (a texture changed): the .blend
    is as the recorded saves after normals left it, so normals stays done; an edit between
    the steps by anything else breaks the chain."""
    blend, _ = _library(tmp_path)
    original = manifest.digest(blend)
    after_normals = _save(blend, b"normals done")
    manifest.write(blend, "run-1", NORMALS, [], original, after_normals, {}, [])
    after_bake = _save(blend, b"bake done")
    manifest.write(blend, "run-2", ARGV, [], after_normals, after_bake, {}, [])
    assert manifest.why_not_done(blend, NORMALS) is None and manifest.why_not_done(blend, ARGV) is None
    rebaked = _save(blend, b"bake again")
    manifest.write(blend, "run-3", ARGV, [], after_bake, rebaked, {}, [])  # replaces the bake's record
    assert [r["argv"] for r in manifest.records(blend)] == [NORMALS, ARGV]
    assert manifest.why_not_done(blend, NORMALS) is None and manifest.why_not_done(blend, ARGV) is None
    _save(blend, b"edited by hand")
    assert manifest.why_not_done(blend, NORMALS) == "a.blend changed since"
    assert manifest.why_not_done(blend, ARGV) == "a.blend changed since"


def test_a_run_recognises_its_own_record_and_junk_is_no_record(tmp_path):
    blend, _ = _library(tmp_path)
    state = manifest.digest(blend)
    manifest.write(blend, "run-1", ARGV, [], state, state, {}, [])
    assert manifest.find(blend, ARGV, "run-1")["run"] == "run-1"
    assert manifest.find(blend, ARGV, "run-2") is None
    junk = [
        "{not json",
        json.dumps({"version": 99, "records": [], "history": []}),
        json.dumps({"version": 1, "argv": ARGV, "blend": [1, 2], "outputs": ["a list"]}),  # the old shape
        json.dumps({"version": manifest.VERSION, "records": [{"argv": ARGV}], "history": []}),
        json.dumps({"version": manifest.VERSION, "records": "no", "history": []}),
    ]
    for text in junk:
        with open(manifest.path_for(blend), "w") as stream:
            stream.write(text)
        assert manifest.records(blend) == [] and manifest.why_not_done(blend, ARGV) is not None, text
