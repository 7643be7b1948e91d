"""Start Blender (the bpy module) with the built extension installed, as a user has it.

The one start-up used by the integration tests (tests/integration/conftest.py), the
benchmark, the scripts in tools/ and docs/, and bin/shading-models. It never imports bpy
itself at import time; the callers add tools/ to ``sys.path`` and ``import blender_env``.

In steps, for callers that need them apart (the tests install in a fixture):

1. :func:`user_folder`: a throwaway Blender user folder, set as ``BLENDER_USER_RESOURCES``
   before ``import bpy`` (the more specific ``BLENDER_USER_*`` variables are dropped, so
   the user's own configuration is never read or written);
2. :func:`import_bpy`, then :func:`check_user_folder`;
3. :func:`find_zip` (``$SHADING_MODELS_ZIP``, else the newest ``dist/shading_models-*.zip``)
   and :func:`install` (``package_install_files`` into ``user_default``, enabled).

:func:`start` does them all. Everything that goes wrong raises :class:`SetupError`, whose
message says why; each caller reports it in its own way.

The user folder is removed at exit: by an ``atexit`` handler, on SIGTERM and SIGHUP (when
nobody else handles them; Ctrl-C's KeyboardInterrupt takes the normal exit), and by
:func:`leave`, which bpy 4.5's callers leave through (its exit handlers can deadlock, so
they are skipped with ``os._exit``).
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import importlib
import os
import shutil
import signal
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType
from typing import NoReturn

REPO = Path(__file__).resolve().parents[1]
DIST = REPO / "dist"
EXTENSION_ID = "shading_models"
REPO_ID = "user_default"
MODULE = f"bl_ext.{REPO_ID}.{EXTENSION_ID}"
ZIP_VARIABLE = "SHADING_MODELS_ZIP"

# They would win over BLENDER_USER_RESOURCES: dropped, so every user path lies in the folder.
_SPECIFIC_VARIABLES = ("BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_EXTENSIONS", "BLENDER_USER_DATAFILES")
# Signals whose default action ends the process without running atexit handlers.
_FATAL_SIGNALS = (signal.SIGTERM, signal.SIGHUP)

_folders: list[Path] = []  # made by user_folder(), not yet removed
_removal_registered = False


class SetupError(Exception):
    """Blender could not be started with the extension installed; the message says why."""


# --- the user folder ------------------------------------------------------------------------


def user_folder(prefix: str = "shading-models-user-") -> Path:
    """Make a throwaway user folder (under $TMPDIR) and point Blender at it. Call before ``import bpy``."""
    if "bpy" in sys.modules:
        raise SetupError("bpy was imported before Blender could be given a throwaway user folder")
    global _removal_registered
    if not _removal_registered:  # before bpy's, so this one runs after bpy's own exit handlers too
        atexit.register(remove_user_folders)
        _remove_on_fatal_signals()
        _removal_registered = True
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    _folders.append(folder)
    os.environ["BLENDER_USER_RESOURCES"] = str(folder)
    for name in _SPECIFIC_VARIABLES:
        os.environ.pop(name, None)
    return folder


def remove_user_folders() -> None:
    """Remove the folders :func:`user_folder` made (safe to call more than once)."""
    while _folders:
        shutil.rmtree(_folders.pop(), ignore_errors=True)


def _remove_on_fatal_signals() -> None:
    """On SIGTERM/SIGHUP: remove the folders (and Blender's session temp folder: none of its exit
    handlers runs either), then die of the signal as before."""
    if threading.current_thread() is not threading.main_thread():
        return  # signal handlers can only be set from the main thread

    def remove_and_die(signum, frame):
        remove_user_folders()
        _remove_session_tempdir()
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)

    for signum in _FATAL_SIGNALS:
        if signal.getsignal(signum) is signal.SIG_DFL:  # leave a caller's own handler alone
            signal.signal(signum, remove_and_die)


# --- bpy ---------------------------------------------------------------------------------------


def import_bpy() -> ModuleType:
    """``import bpy`` (after :func:`user_folder`), with the clean-up registered to run before bpy's exit handlers."""
    if not _folders:
        raise SetupError("import_bpy() before user_folder(): Blender would use the user's own configuration")
    try:
        import bpy
    except ImportError as missing:
        if os.environ.get("SHADING_MODELS_PYTHON"):  # the launcher's choice of Python, not the venv
            raise SetupError(f"SHADING_MODELS_PYTHON={sys.executable} cannot import bpy ({missing}): point it at a "
                             "venv's Python (.venv/bin/python, .venv-4.5/bin/python) or unset it") from None
        raise SetupError(f"{sys.executable} cannot import bpy ({missing}): run 'make venv'") from None
    # atexit runs last-registered first: this runs before the handler bpy registered on import.
    atexit.register(clean_up)
    return bpy


def check_user_folder(bpy: ModuleType, folder: Path) -> None:
    """Blender's user config, scripts and extensions folders must all lie in ``folder``."""
    for kind in ("CONFIG", "SCRIPTS", "EXTENSIONS"):
        path = Path(bpy.utils.user_resource(kind)).resolve()
        if not path.is_relative_to(folder.resolve()):
            raise SetupError(f"Blender's user {kind} folder is {path}, not under {folder}")


def clean_up() -> None:
    """Before the process ends: clear ``driver_namespace`` and remove the user folders.

    Touching ``bpy.app.driver_namespace`` (even reading it) makes a bpy 4.5 process hang at
    exit; clearing it first avoids that.
    """
    bpy = sys.modules.get("bpy")
    if bpy is not None:
        with contextlib.suppress(Exception):
            bpy.app.driver_namespace.clear()
    remove_user_folders()


def hangs_at_exit() -> bool:
    """bpy 4.5 can deadlock in its exit handlers after a session that opened and saved .blend
    files (GlobalState's destructor waits on its delayed-close thread)."""
    bpy = sys.modules.get("bpy")
    return bpy is not None and bpy.app.version < (5, 0, 0)


def leave(code: int, signum: int | None = None) -> NoReturn:
    """Exit with ``code`` once everything is written: on bpy 4.5 through ``os._exit``, after
    :func:`clean_up` (no exit handler runs there), else through ``sys.exit``.

    ``signum``: end by that signal instead (after the same clean-up), as a process stopped
    by it should, so that a shell reports 128 + N and a calling script stops too.
    """
    if signum is not None or hangs_at_exit():
        clean_up()
        _remove_session_tempdir()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):  # a closed pipe must not change how the process ends
                stream.flush()
        with contextlib.suppress(Exception):  # Blender's own C-level prints: neither way out flushes them
            ctypes.CDLL(None).fflush(None)
        if signum is not None:
            signal.signal(signum, signal.SIG_DFL)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, [signum])
            os.kill(os.getpid(), signum)
        os._exit(code)
    sys.exit(code)


def _remove_session_tempdir() -> None:
    """Blender's own ``$TMPDIR/blender_XXXXXX/``, which its skipped exit handlers would remove.

    Unknown (so left) while ``import bpy`` is still under way.
    """
    bpy = sys.modules.get("bpy")
    tempdir = getattr(getattr(bpy, "app", None), "tempdir", "")
    if tempdir and Path(tempdir).name.startswith("blender_"):
        shutil.rmtree(tempdir, ignore_errors=True)


# --- the extension ----------------------------------------------------------------------------


def find_zip() -> Path:
    """``$SHADING_MODELS_ZIP``, else the newest build in dist/."""
    override = os.environ.get(ZIP_VARIABLE)
    if override:
        if not Path(override).is_file():
            raise SetupError(f"{ZIP_VARIABLE}={override}: no such file")
        return Path(override).resolve()
    zips = sorted(DIST.glob(f"{EXTENSION_ID}-*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        raise SetupError(f"no built extension ({DIST}/{EXTENSION_ID}-*.zip): run 'make build' first")
    return zips[-1].resolve()


def batch_copy(zip_path: Path) -> Path:
    """The zip a batch's workers install: a copy named by its content beside it
    (``dist/.batch/shading_models-0.1.0-<sha256[:16]>.zip``, written beside and renamed),
    so a ``make build`` during the batch changes nothing for it, and the copy is on the
    storage a farm's workers see too. Copies of one build are shared by later batches."""
    import hashlib

    data = zip_path.read_bytes()
    folder = zip_path.parent / ".batch"
    copy = folder / f"{zip_path.stem}-{hashlib.sha256(data).hexdigest()[:16]}.zip"
    if copy.is_file() and copy.stat().st_size == len(data):
        return copy
    try:
        folder.mkdir(exist_ok=True)
        beside = folder / f".{copy.name}.{os.getpid()}"
        beside.write_bytes(data)
        os.replace(beside, copy)
    except OSError as failure:
        raise SetupError(f"cannot copy {zip_path} for the batch's workers into {folder}: {failure}") from None
    return copy


def install(bpy: ModuleType, zip_path: Path) -> ModuleType:
    """Install ``zip_path`` into the user folder's ``user_default`` repository and enable it,
    as a user does; returns the add-on's top-level module."""
    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):  # 'STATUS Installed …' is noise
        result = bpy.ops.extensions.package_install_files(repo=REPO_ID, filepath=str(zip_path), enable_on_install=True)
    failed = f"installing {zip_path} into Blender failed"
    if result != {"FINISHED"}:
        raise SetupError(f"{failed}: package_install_files returned {result}")
    if MODULE not in bpy.context.preferences.addons or MODULE not in sys.modules:
        raise SetupError(f"{failed}: {MODULE} is not enabled")
    if not dir(getattr(bpy.ops, EXTENSION_ID)):
        raise SetupError(f"{failed}: {MODULE} registered no bpy.ops.{EXTENSION_ID} operators")
    return sys.modules[MODULE]


def start(prefix: str = "shading-models-user-") -> ModuleType:
    """Import bpy with the extension installed and enabled in a throwaway user folder; returns ``bpy``."""
    zip_path = find_zip()  # before the folder and bpy: a missing build fails at once
    folder = user_folder(prefix)
    bpy = import_bpy()
    check_user_folder(bpy, folder)
    install(bpy, zip_path)
    return bpy


def start_or_exit(program: str) -> ModuleType:
    """:func:`start` for scripts: on failure exit with ``PROGRAM: error: …``."""
    try:
        return start()
    except SetupError as failure:
        sys.exit(f"{program}: error: {failure}")


def cli_without_blender(zip_path: Path) -> ModuleType:
    """The add-on's ``addon/cli`` package imported from ``zip_path`` without Blender (it
    imports bpy only to run a command): for a process that only starts others, the batch
    parent of bin/shading-models. Its modules import one another only."""
    package = "shading_models_without_blender"
    if package not in sys.modules:
        parent = ModuleType(package)
        parent.__path__ = [os.path.join(os.fspath(zip_path), "addon")]  # zipimport reads inside the zip
        sys.modules[package] = parent
    return importlib.import_module(f"{package}.cli")


def open_image_io():
    """OpenImageIO as the add-on finds it (bundled with bpy, off ``sys.path``)."""
    return importlib.import_module(f"{MODULE}.addon.blender.oiio").open_image_io()
