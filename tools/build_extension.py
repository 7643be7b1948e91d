#!/usr/bin/env python3
"""Validate and build the extension zip with the bpy wheel's own builder.

    python tools/build_extension.py [--source-dir DIR] [--output-dir DIR]

Run it with the interpreter of the venv whose Blender should build the package
(the Makefile uses ``$(VENV)/bin/python``). The builder is
``bpy/<series>/scripts/addons_core/bl_pkg/cli/blender_ext.py``; it needs only the
standard library, so bpy itself is never imported here. Blender's list of valid tags
is passed to it, as Blender's own ``extension build`` command does.

The zip is built beside its final name and renamed over it, so a batch or a test that
installs dist/*.zip meanwhile gets the old build or the new one, never half a file. The
built zip is then installed into a throwaway Blender once, which writes the command
line's options (the operators' RNA properties) into ``addon/cli/options.json`` in the zip:
``bin/shading-models --help`` reads them without starting Blender (addon/cli/snapshot.py).

Prints the absolute path of the zip on the last line of stdout. Exits non-zero on
any failure.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent

BUILDER_GLOB = "*/scripts/addons_core/bl_pkg/cli/blender_ext.py"
TAGS_GLOB = "*/scripts/modules/_bpy_internal/extensions/tags.py"

# Top-level entries that must never end up in the package; a safety net behind
# the manifest's [build] paths_exclude_pattern.
FORBIDDEN_TOP_LEVEL = {
    "tests", "docs", "tools", "bench", "bin", "out", "dist", ".ci", ".git",
    "Makefile", "pytest.ini", "pyproject.toml",
}
FORBIDDEN_PREFIXES = (".venv", ".git")


def fail(message: str) -> None:
    print(f"build_extension: error: {message}", file=sys.stderr)
    sys.exit(1)


def bpy_package_dir() -> Path:
    spec = importlib.util.find_spec("bpy")  # locate only: importing bpy is slow
    if spec is None or spec.origin is None:
        fail(f"no bpy module for {sys.executable}; run `make venv` first")
    return Path(spec.origin).resolve().parent


def find_one(base: Path, pattern: str, what: str, required: bool = True) -> Path | None:
    found = sorted(base.glob(pattern))
    if not found:
        if required:
            fail(f"no {what} ({pattern}) under {base}")
        return None
    if len(found) > 1:
        fail(f"more than one {what} under {base}: {', '.join(map(str, found))}")
    return found[0]


def run_builder(builder: Path, args: list[str]) -> None:
    cmd = [sys.executable, str(builder), *args]
    result = subprocess.run(cmd)
    if result.returncode != 0:
        fail(f"`{' '.join(cmd)}` exited with {result.returncode}")


def check_zip(zip_path: Path) -> None:
    with zipfile.ZipFile(zip_path) as zf:
        bad_entry = zf.testzip()
        if bad_entry is not None:
            fail(f"{zip_path}: corrupt entry {bad_entry}")
        names = zf.namelist()
    if "blender_manifest.toml" not in names:
        fail(f"{zip_path}: no blender_manifest.toml at the top level")
    if "__init__.py" not in names:
        fail(f"{zip_path}: no __init__.py at the top level")
    leaked = sorted(
        n for n in names
        if n.split("/", 1)[0] in FORBIDDEN_TOP_LEVEL
        or n.startswith(FORBIDDEN_PREFIXES)
        or "/__pycache__/" in f"/{n}"
    )
    if leaked:
        fail(f"{zip_path}: development files leaked into the package: {', '.join(leaked[:10])}"
             " (fix [build] paths_exclude_pattern in blender_manifest.toml)")


SNAPSHOT = "addon/cli/options.json"  # addon/cli/snapshot.py reads it
_SNAPSHOT_SCRIPT = """
import importlib, sys
sys.path.insert(0, sys.argv[1])
import blender_env
blender_env.start("shading-models-build-")
snapshot = importlib.import_module(blender_env.MODULE + ".addon.cli.snapshot")
commands = importlib.import_module(blender_env.MODULE + ".addon.cli.commands")
with open(sys.argv[2], "w", encoding="utf-8") as stream:
    stream.write(snapshot.dump(commands.COMMANDS))
blender_env.leave(0)
"""


def add_snapshot(zip_path: Path, folder: Path) -> None:
    """Install ``zip_path`` into a throwaway Blender, have it write the options' snapshot, add it to the zip."""
    out = folder / "options.json"
    env = {**os.environ, "SHADING_MODELS_ZIP": str(zip_path)}
    env.pop("SHADING_MODELS_PYTHON", None)
    result = subprocess.run([sys.executable, "-c", _SNAPSHOT_SCRIPT, str(REPO_ROOT / "tools"), str(out)], env=env,
                            stdout=subprocess.DEVNULL)
    if result.returncode != 0 or not out.is_file():
        fail(f"Blender could not write the command line's options from {zip_path} (exit {result.returncode})")
    with zipfile.ZipFile(zip_path, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.write(out, SNAPSHOT)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source-dir", type=Path, default=REPO_ROOT)
    parser.add_argument("--output-dir", type=Path, default=None,
                        help="default: SOURCE_DIR/dist")
    args = parser.parse_args(argv)

    source_dir = args.source_dir.resolve()
    output_dir = (args.output_dir or source_dir / "dist").resolve()
    manifest_path = source_dir / "blender_manifest.toml"
    if not manifest_path.is_file():
        fail(f"no {manifest_path}")
    if not (source_dir / "__init__.py").is_file():
        fail(f"no {source_dir / '__init__.py'}: the add-on has no entry point yet")
    try:
        manifest = tomllib.loads(manifest_path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as ex:
        fail(f"{manifest_path}: {ex}")
    zip_path = output_dir / f"{manifest['id']}-{manifest['version']}.zip"

    bpy_dir = bpy_package_dir()
    builder = find_one(bpy_dir, BUILDER_GLOB, "extension builder")
    tags = find_one(bpy_dir, TAGS_GLOB, "list of valid tags", required=False)
    tag_args = [f"--valid-tags={tags}"] if tags else []
    print(f"build_extension: builder {builder}", file=sys.stderr)

    run_builder(builder, ["validate", *tag_args, str(source_dir)])

    output_dir.mkdir(parents=True, exist_ok=True)
    # Built in a folder beside the zip's (the same file system), then renamed over it.
    staging = Path(tempfile.mkdtemp(prefix=".build-", dir=output_dir))
    try:
        built = staging / zip_path.name
        run_builder(builder, ["build", "--source-dir", str(source_dir), "--output-dir", str(staging), *tag_args])
        if not built.is_file():
            fail(f"the builder succeeded but {built} does not exist")
        check_zip(built)
        add_snapshot(built, staging)
        os.replace(built, zip_path)
    finally:
        shutil.rmtree(staging, ignore_errors=True)

    print(zip_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
