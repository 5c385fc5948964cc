#!/usr/bin/env bash
# The core install as a user without torch gets it: `pip install` of the project (no extras)
# into a fresh virtualenv that sees no other packages, then, from an empty folder, the three
# things the core promises: `export c` of a foreign ONNX file (a 64-64 MLP built with onnx alone,
# timed), `sitl` and `eval` of a C policy folder. Prints the venv's size and one JSON line.
# Needs a package index (PyPI, or pip's cache of it): the core's wheels are downloaded.
# The C folder flown is the shipped policy's, exported to ONNX by PROJECT_PYTHON (which has torch).
# usage: .ci/core_install.sh [PROJECT_PYTHON]   (default .venv/bin/python)
source "$(dirname "$0")/common.sh"
copy_tree
"$base_py" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet "$work/src"
if "$work/venv/bin/python" -c "import torch" 2>/dev/null; then
    echo "core install: torch was installed"; exit 1
fi
size_mb=$(du -sm "$work/venv" | cut -f1)

export QUADPILOT_CACHE="$work/cache"
shipped="$work/shipped"
mkdir "$shipped"
"$PROJECT_PY" -m quadpilot.cli export onnx "$("$PROJECT_PY" -c \
    'from quadpilot.base.resources import shipped_policy; print(shipped_policy())')" \
    --out "$shipped/policy.onnx" >/dev/null

user="$work/user"
mkdir -p "$user/mlp" "$user/policy"
cd "$user"
qp="$work/venv/bin/quadpilot"
"$work/venv/bin/python" "$work/src/tests/onnx_mlp.py" mlp.onnx
times=()
for _ in 1 2 3 4 5; do
    t0=$(date +%s.%N)
    "$qp" export c mlp.onnx --out mlp >/dev/null
    times+=("$(echo "$(date +%s.%N) - $t0" | bc)")
done
export_c_s=$(printf '%s\n' "${times[@]}" | sort -n | sed -n 3p)
"$qp" export c "$shipped/policy.onnx" --out policy >/dev/null
cp "$shipped/policy.onnx" policy/
"$qp" sitl --policy policy --scenario hover --json sitl.json >/dev/null
"$qp" eval policy --scenario hover --json eval.json >/dev/null
"$work/venv/bin/python" - "$size_mb" "$export_c_s" <<'PY'
import json, sys
sitl, ev = json.load(open("sitl.json")), json.load(open("eval.json"))
assert sitl["mismatches"] == 0 and sitl["end_to_end"]["positions_equal"], sitl
print(json.dumps({"core_venv_mb": int(sys.argv[1]), "export_c_64_64_median_s": float(sys.argv[2]),
                  "sitl_hover_steps": sitl["steps"], "sitl_bit_exact_steps": sitl["bit_exact_steps"],
                  "eval_hover_ss_abs_error_m": ev["ss_abs_error_m"]}))
PY
echo "core install: passed (no torch; export c, sitl and eval of a C folder work)"
