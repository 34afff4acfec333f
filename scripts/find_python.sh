#!/usr/bin/env bash
# find_python.sh X.Y: print the path of a Python X.Y interpreter, or fail saying where it looked.
# Looks in pyenv's versions (the CI machines have them), then on PATH (Debian's pythonX.Y), then
# asks uv (`uv python find`, then `uv python install`, which downloads a standalone build from
# GitHub: needs that download to be reachable).
set -euo pipefail

want=${1:?usage: find_python.sh X.Y}
HERE=$(cd "$(dirname "$0")" && pwd)

is_version() {  # is_version PYTHON: true when PYTHON runs and is version $want
    [ -x "$1" ] && [ "$("$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" = "$want" ]
}

# 1. pyenv (newest patch release of X.Y first)
root=${PYENV_ROOT:-$HOME/.pyenv}
if [ -d "$root/versions" ]; then
    for dir in $(ls -d "$root/versions/$want".* 2>/dev/null | sort -rV); do
        if is_version "$dir/bin/python$want"; then echo "$dir/bin/python$want"; exit 0; fi
    done
fi

# 2. PATH
if p=$(command -v "python$want" 2>/dev/null) && is_version "$p"; then echo "$p"; exit 0; fi

# 3. uv (pip-installed into a small venv of its own when not on PATH; it lives outside the
#    repo's .venv, which `make venv` may recreate)
uv=$(command -v uv 2>/dev/null || true)
tools=${XDG_CACHE_HOME:-$HOME/.cache}/impression/uv-venv
if [ -z "$uv" ] && [ -x "$tools/bin/uv" ]; then
    uv=$tools/bin/uv
fi
if [ -z "$uv" ] && command -v python3 >/dev/null 2>&1; then
    echo ">> Python $want: not in pyenv or on PATH; installing uv to provide it" >&2
    if "$HERE/ensure_venv.sh" python3 "$tools" >&2 && "$tools/bin/python" -m pip install -q uv >&2; then
        uv=$tools/bin/uv
    fi
fi
if [ -n "$uv" ]; then
    p=$("$uv" python find "$want" 2>/dev/null || true)
    if [ -z "$p" ] || ! is_version "$p"; then
        echo ">> uv python install $want" >&2
        "$uv" python install "$want" >&2 || true
        p=$("$uv" python find "$want" 2>/dev/null || true)
    fi
    if [ -n "$p" ] && is_version "$p"; then echo "$p"; exit 0; fi
fi

echo "error: Python $want not found: not in $root/versions, no python$want on PATH, and uv" \
     "could not provide it. Install it (e.g. \`pyenv install $want\`) and run make again." >&2
exit 1
