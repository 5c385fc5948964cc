# Sourced by the .ci scripts: a scratch folder removed on exit, the checkout copied into it.
set -euo pipefail
cd "$(dirname "$0")/.."
PROJECT_PY=${1:-.venv/bin/python}
work=$(mktemp -d "${TMPDIR:-/tmp}/quadpilot-ci.XXXXXX")
trap 'rm -rf "$work"' EXIT
# The interpreter the project venv was made from (fresh venvs are made from it too).
base_py=$("$PROJECT_PY" -c "import sys, os; print(os.path.join(sys.base_prefix, 'bin', 'python3'))")

# The working tree (ignored files left out) copied to $work/src, so that builds' staging
# folders never land in the checkout.
copy_tree() {
    mkdir "$work/src"
    if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
        git ls-files -co --exclude-standard -z | tar -cf - --null -T - | tar -xf - -C "$work/src"
    else
        tar -cf - --exclude=./.venv --exclude=./.cache --exclude=./build --exclude=./runs . |
            tar -xf - -C "$work/src"
    fi
}
