"""Integration tests: the built extension, installed into real Blender (the bpy module).

Session (through tools/blender_env.py, the start-up bench, tools and bin/shading-models
share): a throwaway Blender user folder is made *before* ``import bpy`` (so nothing
touches ~/.config/blender), the newest ``dist/shading_models-*.zip`` is installed
into its ``user_default`` repository and enabled, and the add-on is checked to have
registered its operators.

Every test in this folder gets an empty scene (autouse ``clean_scene``).

Fixtures: ``clean_scene`` (autouse, the empty scene), ``extension`` (session info:
zip, module name, user folder), ``addon_module`` (the installed add-on's module),
``undo`` (helpers for undo in background mode, see ``UndoHelper``).

Environment: ``SHADING_MODELS_ZIP`` picks a zip instead of the newest one in dist/.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO_ROOT / "tools"))
import blender_env  # noqa: E402  (the one start-up of tests, bench, tools and bin/shading-models)

ADDON_MODULE = blender_env.MODULE

# --- a throwaway user folder, before bpy is imported ----------------------------------
# BLENDER_USER_RESOURCES is the root of config/, scripts/, extensions/, datafiles/; the
# more specific BLENDER_USER_* variables are dropped, so every user path derives from the
# temp folder (checked below). Removed at exit, on SIGTERM, and in pytest_unconfigure.
try:
    USER_DIR = blender_env.user_folder("shading-models-blender-user-")
    bpy = blender_env.import_bpy()
    blender_env.check_user_folder(bpy, USER_DIR)
except blender_env.SetupError as failure:
    raise pytest.UsageError(
        f"tests/integration/conftest.py: {failure}; do not import bpy in tests/unit or in a root conftest."
    ) from None

from launcher import launcher_command, make_scene, slow_import_of_bpy, stop_signals  # noqa: E402  (imports bpy: after its set-up)


# --- the zip ---------------------------------------------------------------------------
def _find_zip() -> Path:
    try:
        return blender_env.find_zip()
    except blender_env.SetupError as failure:
        pytest.fail(str(failure), pytrace=False)


_NOT_PACKAGED_TOP = {"tests", "docs", "tools", "bench", "bin", "farm", "out", "dist", "__pycache__"}


def _newest_source_mtime() -> float:
    """Newest mtime of the files that go into the zip (roughly: what the manifest keeps)."""
    newest = 0.0
    for dirpath, dirnames, filenames in os.walk(REPO_ROOT):
        top = dirpath == str(REPO_ROOT)
        dirnames[:] = [d for d in dirnames
                       if not d.startswith(".") and d != "__pycache__" and not (top and d in _NOT_PACKAGED_TOP)]
        for name in filenames:
            if name.endswith((".py", ".toml")):
                newest = max(newest, os.stat(os.path.join(dirpath, name)).st_mtime)
    return newest


@dataclass(frozen=True)
class ExtensionInfo:
    zip_path: Path
    module_name: str
    user_dir: Path


def _ensure_enabled() -> None:
    # A test may disable the add-on (e.g. to test unregister()); bring it back.
    if ADDON_MODULE not in bpy.context.preferences.addons:
        result = bpy.ops.preferences.addon_enable(module=ADDON_MODULE)
        if result != {"FINISHED"} or ADDON_MODULE not in bpy.context.preferences.addons:
            pytest.fail(f"could not re-enable {ADDON_MODULE}: {result}", pytrace=False)


def current_zip(say=print) -> Path:
    """The zip to test: ``$SHADING_MODELS_ZIP`` as it is, else dist/'s newest, rebuilt first
    (tools/build_extension.py, with this interpreter's Blender) when there is none or the
    add-on's sources are newer: a test never runs an old build, and a build that fails fails
    the session."""
    if os.environ.get("SHADING_MODELS_ZIP"):
        return _find_zip()
    zips = sorted((REPO_ROOT / "dist").glob(f"{blender_env.EXTENSION_ID}-*.zip"), key=lambda p: p.stat().st_mtime)
    if zips and zips[-1].stat().st_mtime >= _newest_source_mtime():
        return zips[-1].resolve()
    say(f"{zips[-1].name if zips else 'no zip'} is older than the add-on's sources: rebuilding it")
    built = subprocess.run([sys.executable, str(REPO_ROOT / "tools" / "build_extension.py")], capture_output=True,
                           text=True, cwd=REPO_ROOT)
    if built.returncode != 0:
        pytest.fail(f"the extension zip is out of date and rebuilding it failed:\n{built.stdout}{built.stderr}",
                    pytrace=False)
    return _find_zip()


@pytest.fixture(scope="session")
def extension(request) -> ExtensionInfo:
    """Install and enable the built zip (rebuilt when out of date) once per session."""
    capture = request.config.pluginmanager.get_plugin("capturemanager")

    def say(line: str) -> None:  # on the terminal, not into the first test's captured output
        with capture.global_and_fixture_disabled():
            print(f"\n{line}", flush=True)

    zip_path = current_zip(say)
    try:
        blender_env.install(bpy, zip_path)
    except blender_env.SetupError as failure:
        pytest.fail(str(failure), pytrace=False)
    return ExtensionInfo(zip_path=zip_path, module_name=ADDON_MODULE, user_dir=USER_DIR)


@pytest.fixture(scope="session")
def addon_module(extension: ExtensionInfo):
    """The installed add-on's top-level module (``bl_ext.user_default.shading_models``)."""
    return sys.modules[extension.module_name]


@pytest.fixture(scope="session")
def installed(extension):
    """``installed("addon.blender.files")``: a module of the installed add-on (not the repo's sources)."""
    return lambda name: importlib.import_module(f"{extension.module_name}.{name}")


@pytest.fixture(scope="module")
def files(installed):
    return installed("addon.blender.files")


@pytest.fixture(scope="module")
def oiio(installed):
    return installed("addon.blender.oiio").open_image_io()


@pytest.fixture(scope="module")
def color(installed):
    return installed("addon.shading.color")


@pytest.fixture(autouse=True)
def clean_scene(extension: ExtensionInfo):
    """Give each test an empty scene; yields ``bpy.context.scene``.

    Choice (measured with bpy 4.5.17, 5.0.1 and 5.3.1):
    ``read_homefile(use_empty=True, use_factory_startup=True)``: 6-9 ms, no objects,
    meshes, materials, images, worlds or node groups left, scene settings back to
    factory values, and the add-on stays registered and enabled (register() not called
    again, Scene pointer properties still attached). ``use_factory_startup`` keeps a
    startup.blend that a test might save from being loaded.
    Rejected: ``read_factory_settings(use_empty=True)`` resets the preferences, which
    *unregisters* the add-on (unregister() runs; operators and Scene properties are
    gone) on all three versions; re-enabling it after each reset works but costs
    40-55 ms and a full unregister/register per test. Deleting datablocks by hand
    leaves scene settings and is easy to get incomplete.
    Preferences changed by a test are NOT reset.
    The undo stack is freed by the reset (see the ``undo`` fixture).
    """
    _ensure_enabled()
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    yield bpy.context.scene


class UndoHelper:
    """Undo in background mode (measured, bpy 4.5.17 / 5.0.1 / 5.3.1).

    - The undo system is off at startup in background mode, and every file load
      (``clean_scene``) frees it; the first ``ed.undo_push()`` initialises it.
      No context override is needed: the bpy module has a window and screen.
    - Operators called from Python push an undo step only when called with the
      positional undo flag, ``bpy.ops.x.y('EXEC_DEFAULT', True, **props)``, and only if
      their ``bl_options`` contain ``'UNDO'`` (so this also tests that flag).
    - ``ed.undo()`` needs a step before the active one; it reloads the data, so Python
      references to datablocks die (``ReferenceError``): fetch them again by name.
    """

    def baseline(self, message: str = "test baseline") -> None:
        """Call after building the test's scene: the state ``undo()`` returns to."""
        bpy.ops.ed.undo_push(message=message)

    def push(self, message: str) -> None:
        """Record a step after editing data directly from Python."""
        bpy.ops.ed.undo_push(message=message)

    def call(self, operator, **props) -> set[str]:
        """Run ``operator`` (e.g. ``bpy.ops.shading_models.bake``) as a user would:
        with an undo step pushed when it has the 'UNDO' option."""
        return operator("EXEC_DEFAULT", True, **props)

    def can_undo(self) -> bool:
        return bool(bpy.ops.ed.undo.poll())

    def undo(self) -> None:
        if not self.can_undo():
            raise AssertionError("nothing to undo (no baseline, or the operator pushed no undo step)")
        bpy.ops.ed.undo()

    def redo(self) -> None:
        bpy.ops.ed.redo()


@pytest.fixture
def undo(clean_scene) -> UndoHelper:
    """Helpers to test undo; call ``undo.baseline()`` once the scene is set up."""
    return UndoHelper()


_HERE = Path(__file__).resolve().parent


# Fixtures that start the launcher, Blender in another process (test_cli.py): seconds a test.
_LAUNCHER_FIXTURES = {"run", "start"}


def _starts_blender(item) -> bool:
    """A test that starts Blender in another process: through the launcher fixtures, or in a
    module that runs the launcher itself (it imports ``launcher_command`` from elsewhere)."""
    parametrized = set(getattr(getattr(item, "callspec", None), "params", {}))  # an argument called run is no fixture
    if _LAUNCHER_FIXTURES & (set(getattr(item, "fixturenames", ())) - parametrized):
        return True
    module = getattr(item, "module", None)
    command = getattr(module, "launcher_command", None)
    return command is not None and command.__module__ != module.__name__


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _HERE in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.integration)
            if _starts_blender(item):  # the fast loop (README) leaves these out: -m "not slow"
                item.add_marker(pytest.mark.slow)


def _session_lines() -> list[str]:
    try:
        zip_path = os.environ.get("SHADING_MODELS_ZIP") or _find_zip()
    except pytest.fail.Exception:
        zip_path = "none (run make build)"
    return [
        f"blender: bpy {bpy.app.version_string} (python {sys.version.split()[0]})",
        f"extension zip: {zip_path}",
        f"blender user folder: {USER_DIR}",
    ]


def pytest_report_header(config):
    # Only shown when this folder is given on the command line (pytest calls this hook
    # for initial conftests only); the terminal summary below always shows it.
    return _session_lines()


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    terminalreporter.write_sep("-", "integration")
    for line in _session_lines():
        terminalreporter.write_line(line)


_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    blender_env.clean_up()
    if blender_env.hangs_at_exit() and _EXIT_STATUS:
        # bpy 4.5 can deadlock in its own exit handlers (seen in CI): everything is
        # reported by now, so leave without running them.
        blender_env.leave(_EXIT_STATUS[-1])


# --- the command line: the launcher run in subprocesses (launcher.py), main() in-process ---
@pytest.fixture(scope="module")
def cli(addon_module):
    """The installed add-on's command-line package, ``addon.cli``."""
    return importlib.import_module(addon_module.__name__ + ".addon.cli")


@pytest.fixture
def run(extension, tmp_path):
    """Run ``bin/shading-models ARGS`` in ``tmp_path``."""

    def run(*args: str, through_sh: bool = False, tmpdir: Path | None = None) -> subprocess.CompletedProcess:
        command, env = launcher_command(extension, args, through_sh, tmpdir)
        return subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False)

    return run


@pytest.fixture
def start(extension, tmp_path):
    """Start ``bin/shading-models ARGS`` in ``tmp_path`` with $TMPDIR an empty ``tmp_path/"tmp"``;
    returns the process and that folder. A process still running at the end is killed."""
    processes = []

    def start(*args: str, slow_start: bool = False, ignored: tuple[int, ...] = ()) -> tuple[subprocess.Popen, Path]:
        """``ignored``: signals the launcher inherits ignored (nohup's SIGHUP, say)."""
        tmpdir = tmp_path / "tmp"
        tmpdir.mkdir(exist_ok=True)
        command, env = launcher_command(extension, args, tmpdir=tmpdir)
        if slow_start:
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(slow_import_of_bpy(tmp_path)), env.get("PYTHONPATH")]))

        # The stop signals at their defaults, ``ignored`` aside, whatever this process inherited:
        # a runner started with SIGINT ignored (a script's background job) passed it on, and
        # the launcher keeps an ignored signal ignored, so the Ctrl-C tests failed.
        processes.append(subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True, preexec_fn=stop_signals(ignored)))
        return processes[-1], tmpdir

    yield start
    for process in processes:
        if process.poll() is None:
            process.kill()
            process.communicate()


@pytest.fixture
def blend(tmp_path) -> Path:
    return make_scene(tmp_path / "scene.blend")


@pytest.fixture
def survives_reopen(tmp_path_factory):
    """After the test, save the .blend, open it again and check that every image the add-on
    wrote (a bake no file holds, marked to be packed on saving, or one saved to a file) comes
    back with the same size, depth and visible pixels: colour × alpha, and alpha (issue
    "Nothing lost": what a bake writes survives save and reopen; packed EXR stores colour
    premultiplied, so colour under alpha 0 is not kept, and nobody sees it). Images the
    test itself made and filled with no user, which Blender drops on saving, are not the
    add-on's to keep (a bake into one gives it a fake user).
    Use with ``pytestmark = pytest.mark.usefixtures("survives_reopen")``."""
    yield
    import numpy as np

    def visible(image):
        buffer = np.empty(len(image.pixels), np.float32)
        image.pixels.foreach_get(buffer)
        rgba = buffer.reshape(-1, 4)
        return np.concatenate([rgba[:, :3] * rgba[:, 3:], rgba[:, 3:]], axis=1)

    ours = [
        image for image in bpy.data.images
        if image.source in ("GENERATED", "FILE") and image.has_data and (image.users or image.use_fake_user)
        and (image.get("shading_models_unsaved") or image.filepath_raw or image.packed_file is not None)
    ]
    before = {image.name: (tuple(image.size), image.is_float, visible(image)) for image in ours}
    # Tiled (UDIM) images: Image.pixels reaches tile 1001 only, so every tile is read from
    # its packed bytes or its file (the add-on's reader), before and after.
    tiled = {
        image.name: tile_pixels(image, tmp_path_factory.mktemp("tiles")) for image in bpy.data.images
        if image.source == "TILED" and (image.users or image.use_fake_user) and (image.packed_files or image.filepath_raw)
    }
    if not before and not tiled:
        return
    path = tmp_path_factory.mktemp("reopen") / "reopened.blend"
    assert bpy.ops.wm.save_as_mainfile(filepath=str(path)) == {"FINISHED"}
    assert bpy.ops.wm.open_mainfile(filepath=str(path)) == {"FINISHED"}
    for name, tiles in tiled.items():
        image = bpy.data.images.get(name)
        assert image is not None and image.source == "TILED", f"the tiled image '{name}' is gone after saving and reopening"
        again = tile_pixels(image, tmp_path_factory.mktemp("tiles"))
        assert sorted(again) == sorted(tiles), f"'{name}' reopened with other tiles"
        for number, pixels in tiles.items():
            np.testing.assert_allclose(again[number], pixels, atol=1e-6, err_msg=f"'{name}' tile {number} reopened with other pixels")
    for name, (size, is_float, pixels) in before.items():
        image = bpy.data.images.get(name)
        assert image is not None, f"the image '{name}' is gone after saving and reopening"
        assert (tuple(image.size), image.is_float) == (size, is_float), f"'{name}' changed size or depth on reopening"
        np.testing.assert_allclose(visible(image), pixels, atol=1e-6, err_msg=f"'{name}' reopened with other pixels")


def tile_pixels(image, folder: Path) -> dict:
    """{tile: (H, W, 4) colour × alpha and alpha} of a tiled image, from its packed bytes or files."""
    import numpy as np

    files = importlib.import_module(f"{ADDON_MODULE}.addon.blender.files")
    packed = {p.tile_number: p for p in image.packed_files}
    out = {}
    for tile in image.tiles:
        if tile.number in packed:
            path = folder / f"tile.{tile.number}{os.path.splitext(packed[tile.number].filepath)[1]}"
            path.write_bytes(packed[tile.number].packed_file.data)
        else:
            path = Path(bpy.path.abspath(image.filepath_raw).replace("<UDIM>", str(tile.number)))
        rgba = files.read_pixels(path)
        out[tile.number] = np.concatenate([rgba[..., :3] * rgba[..., 3:], rgba[..., 3:]], axis=-1)
    return out
