"""What a batch is given: its files (after the command's options, or after ``--``) and the
outputs they would write, checked before any file runs. No bpy here."""

from __future__ import annotations

import os
import re
from pathlib import Path

_BACKUP = re.compile(r"\.blend\d+$", re.IGNORECASE)  # Blender's FILE.blend1, FILE.blend2 …


def split_files(args: list[str]) -> tuple[list[str], list[str]]:
    """(options, files): everything after ``--``, else the trailing arguments ending in .blend.

    ``--objects`` takes any number of names, so files cannot simply follow it: a name that
    ends in .blend is taken for a file.
    """
    if "--" in args:
        cut = args.index("--")
        return args[:cut], args[cut + 1:]
    cut = len(args)
    while cut > 0 and args[cut - 1].lower().endswith(".blend"):
        cut -= 1
    return args[:cut], args[cut:]


def _identity(path: str) -> tuple:
    """The same for two paths of one file: its device and inode, else (missing) its resolved path."""
    try:
        status = os.stat(path)  # follows symbolic links
    except OSError:
        return ("path", os.path.normcase(os.path.realpath(path)))
    return ("inode", status.st_dev, status.st_ino)


def unique_files(files: list[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """(each file once, in the order given; (duplicate, the path it repeats) pairs)."""
    first: dict[tuple, str] = {}
    duplicates = []
    for path in files:
        seen = first.setdefault(_identity(path), path)
        if seen is not path:
            duplicates.append((path, seen))
    return list(first.values()), duplicates


def files_problem(options: list[str], given: list[str]) -> str | None:
    """What is wrong with the files given, said before any of them runs."""
    if "--" in given:
        return "a second '--': everything after the first '--' is a file"
    backups = [word for word in options if _BACKUP.search(word)]
    if backups and "--" not in options:
        return (f"{backups[-1]} is taken for an option: only names ending in .blend are files; give files with "
                "other names after '--' (batch COMMAND [options] -- FILE …)")
    return None


def output_option(options: list[str]) -> str | None:
    """The value of ``--output`` among a command's options."""
    value = None
    for index, word in enumerate(options):
        if word == "--output" and index + 1 < len(options):
            value = options[index + 1]
        elif word.startswith("--output="):
            value = word.split("=", 1)[1]
    return value


def output_for(pattern: str, path: str) -> str:
    """``--output`` as the worker of ``path`` makes it absolute: ``{blend}`` filled in, ``//``
    the file's folder, a relative path this process's folder (the workers')."""
    filled = pattern.replace("{blend}", Path(path).stem)
    if filled.startswith("//"):
        filled = os.path.join(os.path.dirname(os.path.abspath(path)), filled[2:])
    return os.path.normpath(os.path.abspath(filled))


def shared_outputs(options: list[str], files: list[str]) -> str | None:
    """Files whose ``--output`` names the same files: one bake would overwrite the other's,
    and a restart with --skip-done would run one of them every time."""
    pattern = output_option(options)
    if not pattern:
        return None
    by_output: dict[str, list[str]] = {}
    for path in files:
        by_output.setdefault(output_for(pattern, path), []).append(path)
    shared = next((paths for paths in by_output.values() if len(paths) > 1), None)
    if shared is None:
        return None
    names = " and ".join(shared[:2]) + (f" (and {len(shared) - 2} more)" if len(shared) > 2 else "")
    root, ext = os.path.splitext(pattern)
    return (f"--output {pattern} names the same files for {names}: one bake would overwrite the other's; "
            f"put {{blend}} in it (--output {root}_{{blend}}{ext})" if "{blend}" not in pattern else
            f"--output {pattern} names the same files for {names}: one bake would overwrite the other's")
