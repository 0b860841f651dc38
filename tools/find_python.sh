#!/usr/bin/env bash
# Print the path of a working CPython 3.12 interpreter (ROS 2 Jazzy's wheels
# are built for it), or a one-line error on stderr and exit 1.
#
# Looked for, in order: $PYTHON312 if set, python3.12 on PATH (the system one
# on Ubuntu 24.04; a pyenv shim only counts if it actually runs), then the
# newest 3.12.x that pyenv has installed.
set -u

works() {
    # True if "$1" runs and is CPython 3.12; prints its real path.
    "$1" -c 'import sys, platform
assert sys.version_info[:2] == (3, 12) and platform.python_implementation() == "CPython"
print(sys.executable)' 2>/dev/null
}

candidates=()
if [ -n "${PYTHON312:-}" ]; then
    candidates+=("$PYTHON312")
fi
if command -v python3.12 >/dev/null 2>&1; then
    candidates+=("$(command -v python3.12)")
fi
if command -v pyenv >/dev/null 2>&1; then
    root="$(pyenv root 2>/dev/null || true)"
else
    root="${PYENV_ROOT:-$HOME/.pyenv}"
fi
if [ -n "$root" ] && [ -d "$root/versions" ]; then
    # Newest 3.12.x first.
    for dir in $(ls -d "$root"/versions/3.12.* 2>/dev/null | sort -rV); do
        candidates+=("$dir/bin/python3.12")
    done
fi
candidates+=(/usr/bin/python3.12 /usr/local/bin/python3.12)

for c in "${candidates[@]}"; do
    [ -x "$c" ] || continue
    if path="$(works "$c")" && [ -n "$path" ]; then
        echo "$path"
        exit 0
    fi
done

echo "error: no Python 3.12 found (ROS 2 Jazzy needs it): install python3.12 (Ubuntu 24.04: apt install python3.12-venv) or 'pyenv install 3.12', or set PYTHON312=/path/to/python3.12" >&2
exit 1
