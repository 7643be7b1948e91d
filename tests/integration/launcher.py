"""The launcher, ``bin/shading-models``, run in subprocesses, and the .blend files it is run on:
helpers the command-line tests share (a helper module: test files import it, never each
other). The fixtures that run it (``run``, ``start``) and ``cli``, ``blend`` are conftest's."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import bpy

import scenes

REPO_ROOT = Path(__file__).resolve().parents[2]
LAUNCHER = REPO_ROOT / "bin" / "shading-models"
EXIT_FAILED, EXIT_USAGE, EXIT_NO_FILE = 1, 2, 3


def launcher_command(extension, args, through_sh: bool = False, tmpdir: Path | None = None) -> tuple[list[str], dict]:
    """argv and environment of ``bin/shading-models ARGS`` with this Python and this session's zip."""
    # The sh part of the launcher picks the Python: make it this one (.venv or .venv-4.5 …).
    env = {**os.environ, "SHADING_MODELS_ZIP": str(extension.zip_path), "SHADING_MODELS_PYTHON": sys.executable}
    if tmpdir is not None:  # where its user folder (and Blender's session folder) go
        env["TMPDIR"] = str(tmpdir)
    command = [str(LAUNCHER)] if through_sh else [sys.executable, str(LAUNCHER)]
    return [*command, *args], env


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def stop_signals(ignored: tuple[int, ...] = ()) -> Callable[[], None]:
    """A ``preexec_fn``: in the child, the stop signals ``ignored`` ignored and the others at
    their defaults, whatever this process inherited (a runner started with SIGINT ignored
    would otherwise pass that on, and the launcher keeps an ignored signal ignored)."""

    def set_up() -> None:
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN if signum in ignored else signal.SIG_DFL)

    return set_up


SLOW_START_SECONDS = 3.0


def sitecustomize(tmp_path: Path, name: str, source: str) -> Path:
    """A folder ``name`` holding a ``sitecustomize.py`` of ``source``: put it on a launcher's
    PYTHONPATH and Python runs it first (a slow import of bpy, none, a clock ahead)."""
    folder = tmp_path / name
    folder.mkdir(exist_ok=True)
    (folder / "sitecustomize.py").write_text(source)
    return folder


def on_import_of_bpy(tmp_path: Path, name: str, action: str) -> Path:
    """A ``sitecustomize`` folder whose finder runs ``action`` (Python lines, indented by 12)
    when ``import bpy`` starts."""
    return sitecustomize(tmp_path, name, (
        "import sys, time\n"
        "class _OnBpy:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'bpy':\n"
        f"{action}"
        "        return None\n"
        "sys.meta_path.insert(0, _OnBpy())\n"
    ))


def slow_import_of_bpy(tmp_path: Path) -> Path:
    """A folder with a ``sitecustomize`` that delays the launcher's ``import bpy`` by
    :data:`SLOW_START_SECONDS`: a test that signals the launcher during its start-up then
    has seconds to do so, not the half second the import takes, on however loaded a
    machine (a starved test once signalled a launcher that had already baked and saved)."""
    return on_import_of_bpy(tmp_path, "slow_start", "            sys.meta_path.remove(self)\n"
                            f"            time.sleep({SLOW_START_SECONDS})\n")


def wait_for(condition: Callable[[], bool], process: subprocess.Popen, seconds: float = 120) -> bool:
    """Poll ``condition`` while ``process`` runs; False when it ended (or time ran out) first."""
    deadline = time.monotonic() + seconds
    while not condition():
        if process.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


class Lines:
    """The lines of a process's stream, read by a thread, so that a test can wait for one
    line with a deadline (a program that never prints it must not hang the test)."""

    def __init__(self, stream):
        import queue
        import threading

        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()
        self.read: list[str] = []

    def _read(self, stream) -> None:
        for line in stream:
            self._queue.put(line)
        self._queue.put(None)

    def until(self, wanted: Callable[[str], bool], seconds: float = 120) -> bool:
        """Whether a ``wanted`` line came within ``seconds`` (the lines go to ``read``)."""
        import queue

        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._queue.get(timeout=left)
            except queue.Empty:
                return False
            if line is None:
                return False
            self.read.append(line)
            if wanted(line):
                return True
        return False

    def rest(self, seconds: float = 60) -> str:
        """Everything read, once the stream has ended (the process's end closes it)."""
        self._thread.join(seconds)
        while not self._queue.empty():
            line = self._queue.get()
            if line is not None:
                self.read.append(line)
        return "".join(self.read)


def make_scene(path: Path, keep_open: bool = False) -> Path:
    """A smooth UV sphere with a material, a sun and a camera, saved to ``path``.

    ``keep_open``: this process goes on with ``path`` as its open file (as Blender has it
    when it calls ``main()``); else it saves a copy, so the file can be appended from later.
    """
    sphere = scenes.uv_sphere("Sphere", segments=16, rings=8)
    sphere.data.materials.append(scenes.material("Clay", ka=0.1, kd=0.7, ks=0.3, shininess=16))
    scenes.sun((0.3, -0.4, 1.0))
    scenes.camera()
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=not keep_open)
    return path


def blend_state(path: Path, before: bytes) -> str:
    """``"old"`` or ``"new"``: ``path`` opens (Blender reads its objects), holds either the bytes
    it had (and no backup is made) or a save, with ``FILE.blend1`` holding the old bytes, as
    docs/batch.md promises."""
    with bpy.data.libraries.load(str(path)) as (source, _target):
        assert source.objects, f"{path} opens but has no objects"
    backup = path.with_name(path.name + "1")
    if path.read_bytes() == before:
        assert not backup.exists(), f"{backup} made, but {path} was not saved"
        return "old"
    assert backup.read_bytes() == before, f"{backup} is not the file as it was before the run"
    return "new"


def leftovers(*folders: Path) -> list[str]:
    """What a stopped run must not leave: ``FILE.blend@`` and ``FILE.blend@@`` (a save under way), hidden
    ``.NAME.tmp-PID-….ext`` images (the atomic writer's), anything in a $TMPDIR given."""
    found = []
    for folder in folders:
        for path in folder.rglob("*"):
            if ".blend@" in path.name or (path.name.startswith(".") and ".tmp-" in path.name):
                found.append(str(path))
    return found


def appended_object(path: Path, name: str):
    """The object as saved in ``path`` (appended into this process's clean scene)."""
    with bpy.data.libraries.load(str(path)) as (source, target):
        assert name in source.objects, f"{path} has no object {name!r}"
        target.objects = [name]
    return target.objects[0]
