#!/usr/bin/env bash
# Build the documentation, executing every tutorial; any warning or cell error fails.
#   scripts/build_docs.sh [OUTDIR]      (default: docs/_build/html)
# Needs: pip install -r docs/requirements.txt && pip install . (or -e .)
# PYTHON selects the interpreter (default: $VIRTUAL_ENV's, else ../venv, else python3).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:-$ROOT/docs/_build/html}"
if [[ -z "${PYTHON:-}" ]]; then
  if [[ -n "${VIRTUAL_ENV:-}" ]]; then PYTHON="$VIRTUAL_ENV/bin/python"
  elif [[ -x "$ROOT/../venv/bin/python" ]]; then PYTHON="$ROOT/../venv/bin/python"
  else PYTHON="python3"; fi
fi

# The notebook kernel is started as `python -m ipykernel_launcher`, resolved against PATH
# (jupyter maps a bare "python" to the running interpreter, but be explicit).
if [[ "$PYTHON" == */* ]]; then export PATH="$(cd "$(dirname "$PYTHON")" && pwd):$PATH"; fi
# Small numerical kernels: extra BLAS/torch threads only fight on a 2-core machine.
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"

"$PYTHON" -c "import importlib, sphinx, myst_nb, furo, ipykernel, control, torch
importlib.import_module('sphinx-mathjax-offline')" || {
  echo "build_docs: missing docs dependencies; run: $PYTHON -m pip install -r docs/requirements.txt" >&2
  exit 2
}

start=$(date +%s)
rm -rf "$ROOT/docs/_build/jupyter_execute" "$ROOT/docs/_build/.doctrees"
"$PYTHON" -m sphinx -W --keep-going -b html -d "$ROOT/docs/_build/.doctrees" \
  "$ROOT/docs" "$OUT"
# offline, a CDN's script or stylesheet is missing: MathJax and the theme are served locally
"$PYTHON" "$ROOT/scripts/check_offline_html.py" "$OUT"
echo "build_docs: built $OUT in $(( $(date +%s) - start )) s"
