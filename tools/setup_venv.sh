#!/usr/bin/env bash
# Create (or bring up to date) the virtual environment for one Blender series.
#
#   tools/setup_venv.sh BLENDER_SERIES VENV_DIR
#
#   BLENDER_SERIES  5.0 | 4.5 | 5.3
#   VENV_DIR        e.g. .venv, .venv-4.5, .venv-5.3
#
# Idempotent: the pins are recorded in VENV_DIR/.shading-models-stamp; when the
# stamp matches, nothing is installed. A changed pin reinstalls the pins.
# Also installs Blender's system libraries via apt when `ldd` on the bpy module
# reports missing ones, and Mesa's off-screen software OpenGL (libosmesa6, used with
# the pinned PyOpenGL by tests/integration/test_mesa.py, docs/crosschecks.md) when the
# venv's Python cannot load libOSMesa. That step is checked on every run (the stamp
# covers pip pins only) and is skipped when SHADING_MODELS_SKIP_MESA=1; if it fails,
# the venv is still made and the Mesa tests fail saying why.
#
#   tools/setup_venv.sh --npm
#
# installs only npm (Node.js), through apt when it is missing: make validator needs it for
# Khronos' glTF-Validator (tools/node), so that `make test` sets itself up on a fresh machine.
#
# Exit codes: 0 ok, 1 failure, 2 usage error,
#             3 the Python this series needs is not on this machine (callers may skip).
set -euo pipefail

# Pins (checked with `pip index versions …` on PyPI; update together with facts.md).
PIN_PYTEST="9.2.0"
PIN_HYPOTHESIS="6.173.2"
PIN_RUFF="0.17.7"
PIN_PYOPENGL="3.1.10"   # the Mesa cross-check; its raw GL_1_0 bindings are used for feedback mode
PIN_DISTRIBUTED="2026.11.0"  # batch --scheduler (addon/cli/farm.py, docs/farm.md); pins dask to the same version
PIN_OPENJD_CLI="0.8.0"       # `openjd check` / `openjd run` of farm/openjd/bake.yaml (tests/integration/test_farm.py)

EXIT_NO_PYTHON=3

APT_PACKAGES=(libx11-6 libxrender1 libxfixes3 libxi6 libxkbcommon0 libxext6 libsm6 libice6 libgl1)
MESA_APT_PACKAGES=(libosmesa6)

log() { printf 'setup_venv[%s]: %s\n' "${SERIES:-?}" "$*" >&2; }
die() { log "ERROR: $*"; exit 1; }

# apt_install PACKAGE…: as root, or through sudo; says why not when it cannot.
apt_install() {
    command -v apt-get >/dev/null 2>&1 || { log "no apt-get: install the equivalents of: $*"; return 1; }
    local sudo=()
    if [[ "$(id -u)" -ne 0 ]]; then
        command -v sudo >/dev/null 2>&1 || { log "need root (or sudo) to install: $*"; return 1; }
        sudo=(sudo)
    fi
    log "installing via apt: $*"
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q >&2 &&
        "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "$@" >&2
}

if [[ "${1:-}" == --npm && $# -eq 1 ]]; then
    SERIES=npm
    command -v npm >/dev/null 2>&1 && exit 0
    log "npm is not installed (the glTF validator of make test needs it)"
    apt_install nodejs npm || die "could not install nodejs npm"
    command -v npm >/dev/null 2>&1 || die "npm is still missing after installing nodejs npm"
    exit 0
fi

if [[ $# -ne 2 ]]; then
    echo "usage: $0 BLENDER_SERIES VENV_DIR   (series: 5.0, 4.5, 5.3)" >&2
    exit 2
fi
SERIES="$1"
VENV_DIR="$2"

case "$SERIES" in
    5.0) PY_VERSION="3.11"; PIN_BPY="5.0.1" ;;
    4.5) PY_VERSION="3.11"; PIN_BPY="4.5.17" ;;   # newest 4.5 LTS on PyPI
    5.3) PY_VERSION="3.13"; PIN_BPY="5.3.1" ;;    # newest 5.3 on PyPI, needs Python 3.13
    *)
        echo "$0: unknown Blender series '$SERIES' (known: 5.0, 4.5, 5.3)" >&2
        exit 2
        ;;
esac

# --- find the interpreter ----------------------------------------------------
# A pyenv shim can exist on PATH and still fail ("command not found" for the
# version not selected), so every candidate is run before it is accepted.
python_works() {
    local exe="$1"
    [[ -x "$exe" ]] || return 1
    "$exe" -c "import sys, venv, ensurepip; sys.exit(0 if '%d.%d' % sys.version_info[:2] == '$PY_VERSION' else 1)" \
        >/dev/null 2>&1
}

find_python() {
    local candidates=()
    local var="PYTHON${PY_VERSION/./}"        # e.g. PYTHON313 overrides the search
    if [[ -n "${!var:-}" ]]; then
        candidates+=("${!var}")
    fi
    local on_path
    if on_path="$(command -v "python$PY_VERSION" 2>/dev/null)"; then
        candidates+=("$on_path")
    fi
    local pyenv_root="${PYENV_ROOT:-$HOME/.pyenv}"
    local d
    # Newest patch release first.
    while IFS= read -r d; do
        candidates+=("$d/bin/python$PY_VERSION")
    done < <(ls -d "$pyenv_root/versions/$PY_VERSION".* 2>/dev/null | sort -rV)
    candidates+=("/usr/local/bin/python$PY_VERSION" "/usr/bin/python$PY_VERSION")
    local c
    for c in "${candidates[@]}"; do
        if python_works "$c"; then
            # Resolve shims to the real interpreter so the venv does not depend on pyenv.
            "$c" -c 'import sys; print(sys.executable)'
            return 0
        fi
    done
    return 1
}

# --- system libraries --------------------------------------------------------
bpy_module_so() {
    "$VENV_DIR/bin/python" - <<'EOF'
import importlib.util, pathlib, sys
spec = importlib.util.find_spec("bpy")   # locate only; importing bpy is slow
if spec is None or not spec.origin:
    sys.exit(1)
print(pathlib.Path(spec.origin).resolve())
EOF
}

ensure_system_libraries() {
    local so
    so="$(bpy_module_so)" || die "bpy is not installed in $VENV_DIR"
    command -v ldd >/dev/null 2>&1 || { log "no ldd on this machine; skipping the system-library check"; return 0; }
    local missing
    missing="$(ldd "$so" 2>/dev/null | grep 'not found' || true)"
    [[ -z "$missing" ]] && return 0

    log "the bpy module misses system libraries:"
    printf '    %s\n' "$missing" >&2
    apt_install "${APT_PACKAGES[@]}" || die "could not install: ${APT_PACKAGES[*]}"
    missing="$(ldd "$so" 2>/dev/null | grep 'not found' || true)"
    [[ -z "$missing" ]] || die "still missing after apt-get install:"$'\n'"$missing"
}

# --- Mesa (the cross-check against fixed-function OpenGL) ----------------------
# Soft: a failure is reported here, and the tests that need Mesa fail with the reason.
osmesa_loadable() {
    # The names PyOpenGL's osmesa platform tries, in its order.
    "$VENV_DIR/bin/python" - <<'EOF'
import ctypes, sys
for name in ["libOSMesa.so"] + [f"libOSMesa.so.{i}" for i in range(9, -1, -1)]:
    try:
        ctypes.CDLL(name)
    except OSError:
        continue
    sys.exit(0)
sys.exit(1)
EOF
}

ensure_mesa() {
    if [[ "${SHADING_MODELS_SKIP_MESA:-}" == 1 ]]; then
        log "SHADING_MODELS_SKIP_MESA=1: not checking for Mesa (libOSMesa)"
        return 0
    fi
    osmesa_loadable && return 0
    local why=""
    log "libOSMesa cannot be loaded"
    if ! apt_install "${MESA_APT_PACKAGES[@]}"; then
        why="${MESA_APT_PACKAGES[*]} could not be installed (Debian's OSMesa)"
    elif ! osmesa_loadable; then
        why="${MESA_APT_PACKAGES[*]} is installed, but Python still cannot load libOSMesa"
    fi
    if [[ -n "$why" ]]; then
        log "WARNING: Mesa is not set up: $why."
        log "WARNING: tests/integration/test_mesa.py will fail; set SHADING_MODELS_SKIP_MESA=1 to skip it."
    fi
    return 0
}

# --- venv ----------------------------------------------------------------------
STAMP="$VENV_DIR/.shading-models-stamp"
PINS=("bpy==$PIN_BPY" "pytest==$PIN_PYTEST" "hypothesis==$PIN_HYPOTHESIS" "ruff==$PIN_RUFF" "PyOpenGL==$PIN_PYOPENGL"
      "distributed==$PIN_DISTRIBUTED" "openjd-cli==$PIN_OPENJD_CLI")
WANT_STAMP="python=$PY_VERSION ${PINS[*]}"

venv_python_ok() {
    [[ -x "$VENV_DIR/bin/python" ]] && python_works "$VENV_DIR/bin/python"
}

if venv_python_ok && [[ -f "$STAMP" ]] && [[ "$(cat "$STAMP")" == "$WANT_STAMP" ]]; then
    ensure_system_libraries
    ensure_mesa
    log "up to date: $VENV_DIR ($WANT_STAMP)"
    exit 0
fi

if ! venv_python_ok; then
    if ! PYTHON="$(find_python)"; then
        log "python$PY_VERSION not found (tried \$PYTHON${PY_VERSION/./}, PATH, pyenv, /usr/local/bin, /usr/bin);"
        log "Blender $SERIES needs Python $PY_VERSION; install it or set \$PYTHON${PY_VERSION/./} (exit $EXIT_NO_PYTHON)."
        exit "$EXIT_NO_PYTHON"
    fi
    if [[ -e "$VENV_DIR" ]]; then
        log "$VENV_DIR exists but has no working Python $PY_VERSION: recreating it"
        rm -rf -- "$VENV_DIR"
    fi
    log "creating $VENV_DIR with $PYTHON"
    "$PYTHON" -m venv "$VENV_DIR"
fi

rm -f -- "$STAMP"
log "installing ${PINS[*]}"
start=$SECONDS
"$VENV_DIR/bin/python" -m pip install --disable-pip-version-check -q "${PINS[@]}"
"$VENV_DIR/bin/python" -m pip freeze --disable-pip-version-check >"$VENV_DIR/.shading-models-freeze.txt"
log "pip install took $((SECONDS - start)) s"

ensure_system_libraries
ensure_mesa
"$VENV_DIR/bin/python" - "$PIN_BPY" <<'EOF'
import importlib.metadata, sys
got = importlib.metadata.version("bpy")
if got != sys.argv[1]:
    sys.exit(f"bpy {got} installed, {sys.argv[1]} wanted")
EOF

printf '%s' "$WANT_STAMP" >"$STAMP"
log "ready: $VENV_DIR ($WANT_STAMP)"
