"""The command line sets itself up and starts nothing it does not need (issue 26, items 10-12):
help and usage errors without Blender, npm through apt, a copied launcher and a wrong
Python said in words, and a zip rebuilt under a running batch.

Every run is the real launcher (or tools/ script) in a subprocess.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from launcher import LAUNCHER, REPO_ROOT, appended_object, launcher_command, make_scene, on_import_of_bpy


def no_bpy(tmp_path: Path) -> Path:
    """A folder with a ``sitecustomize`` under which ``import bpy`` fails, saying so."""
    return on_import_of_bpy(tmp_path, "no_bpy", "            raise ImportError('bpy imported: Blender started')\n")


def test_help_and_usage_errors_start_no_blender_and_say_what_blender_would(extension, tmp_path):
    """Issue 26, item 12: ``COMMAND --help`` started Blender (3.6 s quiet, 22 s loaded). Now
    help and usage errors come from the options' snapshot in the zip, word for word what
    Blender's RNA gives (the same help from a zip without the snapshot, which starts it)."""
    make_scene(tmp_path / "x.blend")
    _, env = launcher_command(extension, [])
    env = {**env, "PYTHONPATH": str(no_bpy(tmp_path)), "COLUMNS": "100"}

    def launch(*args: str, environment: dict = env) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, str(LAUNCHER), *args], cwd=tmp_path, env=environment,
                              capture_output=True, text=True, timeout=300, check=False)

    texts = {}
    for args in (["--help"], ["bake", "--help"], ["batch", "bake", "--help"], ["x.blend", "export", "--help"]):
        done = launch(*args)
        assert done.returncode == 0 and "bpy imported" not in done.stderr, (args, done.stderr)
        texts[" ".join(args)] = done.stdout
    assert "[--timeout SECONDS] [--skip-done] [--json] [--verbose]" in texts["--help"]  # issue 25: the usage line
    assert texts["batch bake --help"] == texts["bake --help"] and "--model {FLAT,GOURAUD,PHONG,FAST_PHONG}" in texts["bake --help"]
    for args, message in ((["x.blend", "bake", "--model", "glossy"], "argument --model: invalid choice: 'glossy'"),
                          (["x.blend", "--model", "flat", "bake"], "--model comes before the command: give the "
                           "command first, then its options (bake --model …)"),
                          (["batch", "bake", "--resolution", "10", "x.blend"], "10 is outside the range: 64–16384")):
        done = launch(*args)
        assert done.returncode == 2 and message in done.stderr and "bpy imported" not in done.stderr, done.stderr
    assert not (tmp_path / "x.blend1").exists()
    # Without the snapshot the launcher starts Blender for help: the same text.
    bare = tmp_path / "bare.zip"
    with zipfile.ZipFile(extension.zip_path) as source, zipfile.ZipFile(bare, "w") as target:
        for item in source.infolist():
            if not item.filename.endswith("options.json"):
                target.writestr(item, source.read(item.filename))
    with_blender = launch("bake", "--help", environment={**env, "PYTHONPATH": "", "SHADING_MODELS_ZIP": str(bare)})
    assert with_blender.returncode == 0, with_blender.stderr
    assert with_blender.stdout == texts["bake --help"]


def test_npm_is_installed_through_apt_where_it_is_missing(tmp_path):
    """Issue 26, item 12: make test stopped with "npm is not installed". ``setup_venv.sh --npm``
    (make validator runs it) installs nodejs and npm through apt, as Blender's libraries are
    installed; with npm there it does nothing. apt-get and sudo here are stand-ins that
    record their arguments and "install" a stand-in npm."""
    tools = tmp_path / "bin"
    tools.mkdir()
    for name in ("env", "id", "chmod"):
        (tools / name).symlink_to(shutil.which(name))
    log = tmp_path / "apt.log"
    (tools / "apt-get").write_text(
        "#!/bin/bash\n"
        f"echo \"$*\" >> {log}\n"
        f"if [[ $1 == install ]]; then printf '#!/bin/sh\\n' > {tools}/npm; chmod +x {tools}/npm; fi\n")
    (tools / "sudo").write_text("#!/bin/bash\nexec \"$@\"\n")
    for stand_in in ("apt-get", "sudo"):
        (tools / stand_in).chmod(0o755)
    env = {"PATH": str(tools), "HOME": str(tmp_path)}
    script = str(REPO_ROOT / "tools" / "setup_venv.sh")
    done = subprocess.run(["/bin/bash", script, "--npm"], env=env, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert log.read_text().splitlines() == ["update -q", "install -y -q --no-install-recommends nodejs npm"]
    assert (tools / "npm").is_file() and "installing via apt: nodejs npm" in done.stderr
    again = subprocess.run(["/bin/bash", script, "--npm"], env=env, capture_output=True, text=True, check=False)
    assert again.returncode == 0 and len(log.read_text().splitlines()) == 2  # npm is there: apt is not run


def test_a_copied_launcher_and_a_wrong_python_say_so(extension, tmp_path):
    """Issue 26, item 11: a copy of the launcher said "run 'make venv'" though the venv was
    there; SHADING_MODELS_PYTHON set to a Python without bpy said the same."""
    make_scene(tmp_path / "x.blend")
    copy = tmp_path / "bin" / "shading-models"
    copy.parent.mkdir()
    shutil.copy2(LAUNCHER, copy)
    _, env = launcher_command(extension, [])
    done = subprocess.run([str(copy), "x.blend", "bake"], cwd=tmp_path, env={k: v for k, v in env.items()
                          if k != "SHADING_MODELS_PYTHON"}, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 5, done.stdout + done.stderr
    assert done.stderr.strip() == (f"shading-models: error: {copy} is a copy: it runs from its checkout (its .venv, "
                                   f"tools/ and dist/); link to it instead (ln -s CHECKOUT/bin/shading-models "
                                   f"{copy.parent}/)")
    bare = Path(getattr(sys, "_base_executable", sys.executable))
    if subprocess.run([str(bare), "-c", "import bpy"], capture_output=True, check=False).returncode == 0:
        pytest.skip(f"{bare} has bpy: no Python without it to try")
    done = subprocess.run([str(LAUNCHER), "x.blend", "bake"], cwd=tmp_path, env={**env, "SHADING_MODELS_PYTHON": str(bare)},
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 5 and "Traceback" not in done.stderr, done.stderr
    assert f"SHADING_MODELS_PYTHON={bare} cannot import bpy" in done.stderr and "point it at a venv's Python" in done.stderr


@pytest.mark.slow
def test_a_zip_rebuilt_during_a_batch_changes_nothing_for_it_and_a_build_is_never_half_written(extension, tmp_path):
    """Issue 26, item 10: workers installed "the zip this process found" by its path, so one
    batch ran two builds, and the gap while the zip was rewritten failed every remaining
    file. Now the batch's workers install one copy of it, named by its content; and
    ``make build`` writes beside the zip and renames it over."""
    dist = tmp_path / "dist"
    dist.mkdir()
    zip_path = dist / extension.zip_path.name
    shutil.copy2(extension.zip_path, zip_path)
    make_scene(tmp_path / "a.blend")
    for name in ("b", "c"):
        (tmp_path / f"{name}.blend").write_bytes((tmp_path / "a.blend").read_bytes())
    command, env = launcher_command(extension, ["batch", "bake", "--model", "flat", "--name", "One", "--save",
                                                "a.blend", "b.blend", "c.blend"])
    batch = subprocess.Popen(command, cwd=tmp_path, env={**env, "SHADING_MODELS_ZIP": str(zip_path)},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    said = []
    for line in batch.stdout:
        said.append(line)
        if line.startswith("[1/3]"):
            zip_path.write_bytes(b"a build being written")  # what a non-atomic rebuild leaves meanwhile
            break
    out, err = batch.communicate(timeout=300)
    out = "".join(said) + out
    assert batch.returncode == 0, out + err
    assert out.rstrip().endswith("3 ok, 0 failed; 3 saved")
    for name in ("a", "b", "c"):
        assert "One" in appended_object(tmp_path / f"{name}.blend", "Sphere").data.color_attributes
    # The build: the zip at its name is always whole, before and after.
    shutil.copy2(extension.zip_path, zip_path)
    build = subprocess.Popen([sys.executable, str(REPO_ROOT / "tools" / "build_extension.py"), "--output-dir", str(dist)],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    whole = []
    while build.poll() is None:
        whole.append(zipfile.is_zipfile(zip_path))
        time.sleep(0.005)
    assert build.returncode == 0 and all(whole) and len(whole) > 10, (build.returncode, whole.count(False))
    with zipfile.ZipFile(zip_path) as built:
        assert "addon/cli/options.json" in built.namelist()
    assert sorted(p.name for p in dist.iterdir() if not p.name.startswith(".")) == [zip_path.name]
    # Where no copy can be kept (a read-only checkout; here .batch is a file), the batch runs all the same.
    shutil.rmtree(dist / ".batch")
    (dist / ".batch").write_text("in the way")
    done = subprocess.run(command, cwd=tmp_path, env={**env, "SHADING_MODELS_ZIP": str(zip_path)}, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"the workers install {zip_path} as it is when each starts" in done.stderr
