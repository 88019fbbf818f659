#!/usr/bin/env bash
# `sitenav map integrate` on a depth image the simulator renders of the sample building's corridor: the
# occupancy grid, the frontiers at the end of the depth range and the octree file, and clear errors for
# bad poses and intrinsics.
set -euo pipefail
bin=$(cd "${SITENAV_BIN_DIR:?set SITENAV_BIN_DIR to build/bin}" && pwd)
sample=${1:?usage: map_cli_test.sh SAMPLE.ifc}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "map_cli_test: FAIL: $*" >&2; exit 1; }
py=/usr/bin/python3

# The ObjectNav agent's RGB-D camera (640x480, HFOV 79, 0.88 m up) looking east along the corridor.
"$bin/sitenav" sim render --world="$sample" --profile=objectnav_agent --pose=4,7.5,0,0 --out="$dir/frame" >/dev/null \
  || fail "render"
out=$("$bin/sitenav" map integrate --depth="$dir/frame/depth.png" --pose=4,7.5,0.88,0 --intrinsics=79 \
      --out="$dir/map" 2>&1) || fail "integrate: $out"
for f in grid.png frontiers.json map.bt; do [ -s "$dir/map/$f" ] || fail "$f was not written: $out"; done
head -c 8 "$dir/map/grid.png" | od -An -tx1 | grep -q "89 50 4e 47" || fail "grid.png is not a PNG"
head -c 40 "$dir/map/map.bt" | grep -q "Octomap OcTree binary file" || fail "map.bt is not an OctoMap binary file"
# The camera sees 5 m down the corridor: explored area of several square metres and a frontier ahead
# (east of the camera, within the depth range plus a cell or two), none behind it.
"$py" - "$dir/map/frontiers.json" <<'PY' || fail "frontiers do not match the corridor view: $(cat "$dir/map/frontiers.json")"
import json, sys
answer = json.load(open(sys.argv[1]))
assert answer['explored_area_m2'] > 3.0, answer['explored_area_m2']
frontiers = answer['frontiers']
assert frontiers, 'no frontier'
xs = [f['midpoint']['x_m'] for f in frontiers]
assert max(xs) > 7.0, xs
assert min(xs) > 3.5, xs
PY

if out=$("$bin/sitenav" map integrate --depth="$dir/frame/depth.png" --pose=4,7.5 --intrinsics=79 --out="$dir/x" 2>&1); then
  fail "a short pose was accepted"
fi
grep -q -- "--pose" <<<"$out" || fail "bad pose error: $out"
if out=$("$bin/sitenav" map integrate --depth="$dir/frame/depth.png" --pose=4,7.5,0.88,0 --intrinsics=200 --out="$dir/x" 2>&1); then
  fail "a 200 degree field of view was accepted"
fi
grep -q -- "--intrinsics" <<<"$out" || fail "bad intrinsics error: $out"
if out=$("$bin/sitenav" map integrate --depth="$dir/frame/rgb.png" --pose=4,7.5,0.88,0 --intrinsics=79 --out="$dir/x" 2>&1); then
  fail "an RGB image was accepted as depth"
fi
echo "map_cli_test: passed"
