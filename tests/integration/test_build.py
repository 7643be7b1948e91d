"""The zip the tests install is never older than the add-on's sources: it is rebuilt first
(tests/integration/conftest.py, ``current_zip``), or the session fails."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_a_zip_older_than_the_sources_is_rebuilt_before_the_tests_run(tmp_path):
    zips = sorted((REPO_ROOT / "dist").glob("shading_models-*.zip"), key=lambda p: p.stat().st_mtime)
    assert zips, "make build first"
    zip_path = zips[-1]
    os.utime(zip_path, (1_000_000_000, 1_000_000_000))  # 2001: older than every source
    env = {k: v for k, v in os.environ.items() if k not in ("SHADING_MODELS_ZIP", "PYTEST_ADDOPTS")}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", f"--basetemp={tmp_path / 'run'}",
         "tests/integration/test_register.py::test_what_register_adds_is_found_by_this_test"],
        cwd=REPO_ROOT, capture_output=True, text=True, env=env, timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "is older than the add-on's sources: rebuilding it" in done.stdout
    assert zip_path.stat().st_mtime > 1_000_000_000, "rebuilt"
    assert "warning" not in done.stdout.lower(), "a rebuild, not a warning"
