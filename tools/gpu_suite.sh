#!/usr/bin/env bash
# The whole test suite on a GPU, the cross-device agreement tests (tests/test_cross_device.py)
# among it, with a junit XML and the measured CPU-CUDA differences:
#
#   tools/gpu_suite.sh [DEVICE] [OUT]      DEVICE: cuda:0 (default); OUT: runs/gpu_suite (default)
#
# writes OUT/suite.xml (junit), OUT/suite.log (pytest's output: skips with their reasons, the
# slowest tests, the wall time) and OUT/cross_device.txt (each agreement test's largest relative
# difference per field, from the XML's properties). Needs warpsph installed with its test extra
# (pip install -e ".[test]") and a CUDA device that Warp sees; exits 3 without one. The exit
# status is pytest's.
set -uo pipefail
cd "$(dirname "$0")/.."
device=${1:-cuda:0}
out=${2:-runs/gpu_suite}
python=${PYTHON:-python3}  # PYTHON=...: another interpreter
"$python" - <<'PY' || exit 3
import sys

try:
    import warp as wp
    from warpsph.runtime import init_warp
except ImportError as error:
    sys.exit(f'gpu_suite: {error} (pip install -e ".[test]" first)')
init_warp()
if wp.get_cuda_device_count() == 0:
    sys.exit("gpu_suite: Warp sees no CUDA device here")
PY
mkdir -p "$out"
"$python" -m pytest -q -rs -p no:cacheprovider --durations=20 --device "$device" --junitxml="$out/suite.xml" \
    -o junit_family=xunit1 2>&1 \
    | tee "$out/suite.log"
status=${PIPESTATUS[0]}
"$python" - "$out/suite.xml" > "$out/cross_device.txt" <<'PY'
import sys
import xml.etree.ElementTree as ET

for case in ET.parse(sys.argv[1]).iter("testcase"):
    found = {p.get("name"): float(p.get("value")) for p in case.iter("property") if p.get("name").startswith("rel_")}
    if found:
        print(case.get("name"), " ".join(f"{k[4:]}={v:.2e}" for k, v in found.items()))
PY
cat "$out/cross_device.txt"
exit "$status"
