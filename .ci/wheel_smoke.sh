#!/usr/bin/env bash
# The wheel as a new user gets it: build it, install it (not editable) into a fresh virtualenv,
# and run `quadpilot demo` from an empty folder that holds a train.py and a sim/ of the user's
# own (which must neither shadow quadpilot's modules nor be shadowed by them). Dependencies are
# not downloaded again: the fresh venv sees the project venv's packages through a .pth line.
# Fails unless the demo prints BIT-EXACT and nothing was written into site-packages.
# usage: .ci/wheel_smoke.sh [PROJECT_PYTHON]   (default .venv/bin/python)
source "$(dirname "$0")/common.sh"
copy_tree
"$PROJECT_PY" -m pip wheel --quiet --no-deps --no-build-isolation -w "$work/dist" \
    "$work/src" >/dev/null
# The project venv's package folders (those it reaches through .pth lines included).
deps=$("$PROJECT_PY" -c \
    "import sys; print('\n'.join(p for p in sys.path if p.endswith('-packages')))")
# One import package: nothing but quadpilot/ (and its .dist-info) at the top of the wheel.
"$PROJECT_PY" - "$work"/dist/quadpilot-*.whl <<'PY'
import sys, zipfile
tops = {name.split("/")[0] for name in zipfile.ZipFile(sys.argv[1]).namelist()}
extra = sorted(t for t in tops if t != "quadpilot" and not t.endswith(".dist-info"))
sys.exit(f"wheel smoke: top-level entries besides quadpilot: {extra}" if extra else 0)
PY
"$base_py" -m venv "$work/venv"
site=$("$work/venv/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
echo "$deps" > "$site/zz-project-deps.pth"
"$work/venv/bin/python" -m pip install --quiet --no-deps --no-index "$work"/dist/quadpilot-*.whl

user="$work/user"
mkdir -p "$user/sim"
echo 'raise SystemExit("the user train.py was imported")' > "$user/train.py"
echo 'raise SystemExit("the user sim/ was imported")' > "$user/sim/__init__.py"
before=$(find "$site/quadpilot" -type f ! -name '*.pyc' | sort | xargs sha256sum)
cd "$user"
export QUADPILOT_CACHE="$work/cache"
"$work/venv/bin/python" -c "import quadpilot, gymnasium as gym; gym.make('quadpilot/Hover-v0')"
"$work/venv/bin/quadpilot" demo --out "$work/demo" | tee "$work/demo.log"
grep -q "^verdict: BIT-EXACT" "$work/demo.log"
after=$(find "$site/quadpilot" -type f ! -name '*.pyc' | sort | xargs sha256sum)
[ "$before" = "$after" ] || { echo "wheel smoke: site-packages changed"; exit 1; }
[ "$(ls "$user" | tr '\n' ' ')" = "sim train.py " ] || {
    echo "wheel smoke: wrote into $user"; exit 1; }
echo "wheel smoke: passed (wheel installed in a fresh venv, demo BIT-EXACT from an empty folder)"
