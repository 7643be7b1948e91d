"""An image file written atomically: OpenImageIO writes a temporary file next to the
target, which then takes the target's name in one rename.

So the target is never half-written: after any failure (OpenImageIO's, the disk's, an
interrupt) no new file is left behind and an existing one is unchanged. Errors are
OSError subclasses naming the target or its folder.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

import numpy as np

from .oiio import open_image_io

# Bytes of the target's stem kept in the temporary name, which must stay within the
# usual 255-byte limit of a file name while adding ~25 bytes of its own.
_MAX_TEMP_STEM = 200


def write_image(data: np.ndarray, path: Path, make_spec, overwrite: bool, check=None) -> Path:
    """Write ``data`` (H, W, C, as the file stores it: top row first) to ``path`` with the
    spec ``make_spec(oiio)``; return ``path``.

    ``check(temp, path)`` may inspect the temporary file, and raise, before it takes the
    name. FileExistsError when ``overwrite`` is False and ``path`` exists, even if another
    program creates it while this one writes.
    """
    _check_target(path, overwrite)
    temp = _temp_path(path)
    try:
        _write_oiio(temp, path, data, make_spec)
        if check is not None:
            check(temp, path)
        _move_into_place(temp, path, overwrite)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    return path


def _check_target(path: Path, overwrite: bool) -> None:
    """Fail before writing anything, with an error naming what is wrong."""
    folder = path.parent
    if path.is_dir():
        raise IsADirectoryError(f"cannot write {path}: it is a folder")
    if not folder.exists():
        raise FileNotFoundError(f"cannot write {path}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise NotADirectoryError(f"cannot write {path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write {path}: the folder {folder} is not writable")
    if not overwrite and path.exists():
        raise FileExistsError(f"cannot write {path}: the file exists (overwrite is off)")


def _temp_path(path: Path) -> Path:
    """A fresh hidden name next to ``path``; the real extension stays last for OIIO."""
    stem = os.fsencode(path.stem)[:_MAX_TEMP_STEM].decode("utf-8", "ignore")  # never half a character
    return path.with_name(f".{stem}.tmp-{os.getpid()}-{secrets.token_hex(4)}{path.suffix}")


def _write_oiio(temp: Path, final: Path, data: np.ndarray, make_spec) -> None:
    """Write ``data`` to ``temp`` with the spec ``make_spec(oiio)``; OSError naming ``final``
    if OpenImageIO fails."""
    oiio = open_image_io()
    output = oiio.ImageOutput.create(os.fspath(temp))
    if output is None:
        raise OSError(f"cannot write {final}: {oiio.geterror() or 'no OpenImageIO writer'}")
    opened = written = False
    try:
        opened = bool(output.open(os.fspath(temp), make_spec(oiio)))
        written = opened and bool(output.write_image(data))
    except Exception as error:  # the binding raises for some bad input: keep one error type
        raise OSError(f"cannot write {final}: {error}") from error
    finally:
        # close() flushes the file, so it can fail too; it must run after a failure as well.
        closed = bool(output.close()) if opened else False
    if not (written and closed):
        raise OSError(f"cannot write {final}: {output.geterror() or 'OpenImageIO gave no reason'}")


def _move_into_place(temp: Path, path: Path, overwrite: bool) -> None:
    """Rename ``temp`` to ``path`` in one step, so ``path`` is never half-written."""
    try:
        if overwrite or not _link_new(temp, path):
            os.replace(temp, path)
    except FileExistsError:
        raise FileExistsError(f"cannot write {path}: the file exists (overwrite is off)") from None
    except OSError as error:
        raise OSError(f"cannot write {path}: {error.strerror or error}") from error


def _link_new(temp: Path, path: Path) -> bool:
    """Hard-link ``temp`` as ``path`` and drop ``temp``; False where links are unsupported.

    Unlike os.replace, a link fails (FileExistsError) if another program took the name
    since :func:`_check_target` looked, so overwrite=False really never clobbers.
    """
    try:
        os.link(temp, path)
    except FileExistsError:
        raise
    except OSError:
        return False
    temp.unlink(missing_ok=True)
    return True
