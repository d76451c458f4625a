#!/usr/bin/env bash
# Build the throw-away pracmln 1.2.4 venv the grounding benchmark compares against.
#
#   bash bench/peers/setup_pracmln.sh [VENV]      (default /tmp/pracmln-venv)
#
# pracmln 1.2.4 neither installs nor imports on Python 3.11 as published; the
# compatibility patches of docs/BENCHMARKS.md are applied here, inside VENV only
# (never in the project's .venv, never committed): setuptools<60, a .pth that
# imports distutils.command.install before its setup script runs, and StringVar
# imported from tkinter rather than tkinter.filedialog in mlnquery.py/mlnlearn.py.
set -euo pipefail
VENV="${1:-/tmp/pracmln-venv}"
PY="${PYTHON:-python3.11}"

if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c "from pracmln import MLN, Database" 2>/dev/null; then
    echo "pracmln already importable in $VENV"
    exit 0
fi

"$PY" -m venv "$VENV"
"$VENV/bin/pip" install -q numpy scipy "setuptools<60" wheel
SITE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
echo "import distutils.command.install" > "$SITE/distutils_fix.pth"
"$VENV/bin/pip" install -q --no-build-isolation pracmln==1.2.4
for f in "$SITE/pracmln/mlnquery.py" "$SITE/pracmln/mlnlearn.py"; do
    # "from tkinter.filedialog import a, StringVar, b" -> drop StringVar there, import it from tkinter
    if grep -q '^from tkinter.filedialog import .*StringVar' "$f"; then
        sed -i -E '/^from tkinter.filedialog import/{s/, *StringVar//; s/StringVar, *//; a from tkinter import StringVar
}' "$f"
    fi
done
"$VENV/bin/python" -c "from pracmln import MLN, Database, query, learn; print('pracmln ready in $VENV')"
