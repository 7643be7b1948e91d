"""The batch's manifest (addon/cli/manifest.py): what ``--skip-done`` and a retried farm task
read. No bpy: the batch parent reads it without Blender."""

import os

from addon.cli import manifest

ARGV = ["bake", "--model", "flat", "--save"]


def _library(tmp_path):
    blend = tmp_path / "a.blend"
    blend.write_bytes(b"BLENDER-v405 stand-in")
    out = tmp_path / "out.png"
    out.write_bytes(b"png")
    return str(blend), str(out)


def test_a_finished_file_is_done_for_the_same_options_only(tmp_path):
    blend, out = _library(tmp_path)
    assert not manifest.is_done(blend, ARGV)  # no manifest yet
    path = manifest.write(blend, "run-1", ARGV, ["Sphere"], [out])
    assert path == blend + ".shading-models.json" and os.path.isfile(path)
    assert [p.name for p in tmp_path.iterdir() if ".tmp-" in p.name] == []  # written beside, then renamed
    assert manifest.is_done(blend, ARGV)
    assert not manifest.is_done(blend, [*ARGV, "--margin", "2"])
    assert not manifest.is_done(blend, ["normals"])
    record = manifest.read(blend)
    assert record["objects"] == ["Sphere"] and list(record["outputs"]) == [out]


def test_a_changed_blend_or_output_makes_the_file_run_again(tmp_path):
    blend, out = _library(tmp_path)
    manifest.write(blend, "run-1", ARGV, [], [out])
    stamp = os.stat(out).st_mtime_ns
    os.utime(out, ns=(stamp + 10**9, stamp + 10**9))  # rewritten later
    assert not manifest.is_done(blend, ARGV)
    os.utime(out, ns=(stamp, stamp))
    assert manifest.is_done(blend, ARGV)
    os.remove(out)
    assert not manifest.is_done(blend, ARGV)
    manifest.write(blend, "run-2", ARGV, [], [])
    with open(blend, "ab") as stream:  # edited (or saved by someone else) since
        stream.write(b"more")
    assert not manifest.is_done(blend, ARGV)


def test_a_run_recognises_its_own_record_and_junk_is_no_record(tmp_path):
    blend, _ = _library(tmp_path)
    manifest.write(blend, "run-1", ARGV, [], [])
    assert manifest.done_in_run(blend, "run-1")["run"] == "run-1"
    assert manifest.done_in_run(blend, "run-2") is None
    with open(manifest.path_for(blend), "w") as stream:
        stream.write("{not json")
    assert manifest.read(blend) is None and not manifest.is_done(blend, ARGV)
    with open(manifest.path_for(blend), "w") as stream:
        stream.write('{"version": 99, "argv": ["bake", "--model", "flat", "--save"]}')
    assert manifest.read(blend) is None
