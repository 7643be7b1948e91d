"""``--save``: the .blend written beside itself, read back, and only then put in place.

Blender's own save (``wm.save_mainfile``) writes ``FILE.blend@`` and renames it over the
file. Measured with bpy 5.0.1 under ``ulimit -f`` (the same holds for a full disk): a
compressed file (Blender 5's default) that cannot be written whole is renamed into place
all the same, cut short and unreadable, and reported as ``Info: Saved``; an uncompressed
one fails with ``Error: Success``. So the command saves a copy to ``FILE.blend@``, checks
that Blender can read it back (a file cut short has lost its DNA block), and then rotates
it in as File → Save does: the previous file becomes ``FILE.blend1`` (as many versions as
Blender's *Save Versions* preference keeps). A save that fails leaves the file as it was
and says why in words (the file-size limit, a full disk), not Blender's ``Success``.

A symbolic link stays a link: its target is written (and backed up beside itself), its
relative paths unchanged.
"""

from __future__ import annotations

import contextlib
import os
import resource
from pathlib import Path

import bpy

from .blender_lines import sifted
from .exit_codes import EXIT_OK, EXIT_SAVE
from .invocation import Invocation, error
from .lock import Hold


class SaveError(Exception):
    """The file could not be written whole; the message says why."""


def file_size_limit() -> int | None:
    """This process's limit on the size of a file it writes (``ulimit -f``), None when there is none."""
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if limit == resource.RLIM_INFINITY else limit


def _why(folder: str, written: int, reported: str) -> str:
    """Why a write stopped short, in words. Blender's own report names a stale errno after a
    failed write (``Success``, ``No such file or directory`` under ``ulimit -f``), so the
    limits are looked at first."""
    limit = file_size_limit()
    if limit is not None:
        return (f"this process may write files of at most {limit:,} bytes (the file-size limit, ulimit -f), and the "
                f"save did not fit{f' ({written:,} bytes written)' if written else ''}: raise the limit")
    try:
        status = os.statvfs(folder)
    except OSError:
        status = None
    if status is not None and status.f_bavail * status.f_frsize < (1 << 20):
        return f"the disk is full ({status.f_bavail * status.f_frsize:,} bytes free in {folder}): free some space"
    if status is not None and status.f_flag & os.ST_RDONLY:
        return f"the folder {folder} is on a file system mounted read-only"
    if not os.access(folder, os.W_OK):
        return f"the folder {folder} is not writable"
    if reported and reported.strip().lower() != "success":
        return reported
    return "Blender wrote a file it cannot read back, and gave no reason"


def _read_only(target: str) -> str:
    """Why ``target`` cannot be written: a file system mounted read-only (no chmod helps:
    a stranger's pass got that advice on a read-only bind mount), or the file's own mode."""
    folder = os.path.dirname(target) or "."
    try:
        mounted_read_only = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        mounted_read_only = False
    if mounted_read_only:
        return (f"the folder {folder} is on a file system mounted read-only (no file mode changes that): copy the "
                "file to a writable place and save it there")
    return "the file is read-only: make it writable to save it (chmod u+w)"


def _readable(path: str) -> bool:
    """Whether Blender can read ``path`` back whole (its DNA block comes last)."""
    try:
        with bpy.data.libraries.load(path) as (_source, _target):
            pass
    except (OSError, RuntimeError):
        return False
    return True


def _rotate(target: str, temp: str, versions: int) -> None:
    """``temp`` becomes ``target``; the previous ``target`` ``target1``, ``target1`` ``target2`` …"""
    if versions > 0 and os.path.exists(target):
        for number in range(versions - 1, 0, -1):
            if os.path.exists(f"{target}{number}"):
                os.replace(f"{target}{number}", f"{target}{number + 1}")
        os.replace(target, f"{target}1")
    os.replace(temp, target)


def write(target: str, hold: Hold | None) -> None:
    """Save the open file to ``target`` through ``target@``; raises :class:`SaveError`."""
    if os.path.exists(target) and not os.access(target, os.W_OK):  # as Blender's own save refuses it
        raise SaveError(_read_only(target))
    temp = target + "@"
    with contextlib.suppress(FileNotFoundError):
        os.unlink(temp)  # a stale one of a run that was killed
    reported = ""
    try:
        with sifted(lambda line: not line.startswith(("Info: Saved", "Error: "))) as lines:
            bpy.ops.wm.save_as_mainfile(filepath=temp, copy=True, relative_remap=False, check_existing=False)
    except RuntimeError as failure:
        reported = str(failure).strip().removeprefix("Error: ")
    errors = [line.removeprefix("Error: ") for line in lines if line.startswith("Error: ")]
    reported = reported or (errors[-1] if errors else "")
    try:
        written = os.stat(temp).st_size
    except OSError:
        written = 0
    if not written or reported or not _readable(temp):
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise SaveError(_why(os.path.dirname(target), written, reported))
    if hold is not None:
        hold.adopt(temp)  # the new file is held before it takes the name
    versions = bpy.context.preferences.filepaths.save_version
    try:
        _rotate(target, temp, versions)
    except OSError as failure:
        raise SaveError(failure.strerror or str(failure)) from None


def save(invocation: Invocation, command: str, hold: Hold | None = None) -> int:
    """Write the .blend back as File → Save does, or say why not (EXIT_SAVE; the file as it was)."""
    path = bpy.data.filepath
    target = os.path.realpath(path) if os.path.islink(path) else path
    try:
        write(target, hold)
    except SaveError as failure:
        error(invocation, f"cannot save {path}: {failure}", command)
        return EXIT_SAVE
    if target != path:
        print(f"Info: {Path(path).name} is a symbolic link: saved its target {target}", flush=True)
    print(f'Info: Saved "{Path(path).name}"', flush=True)
    return EXIT_OK
