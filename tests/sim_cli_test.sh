#!/usr/bin/env bash
# `sitenav sim render` and `sitenav sim path` on the sample building: the images a robot's camera sees
# (sizes and bit depths as documented, depth that agrees with the corridor), a geodesic path that is
# longer than the straight line to another floor, and clear errors for bad poses.
set -euo pipefail
bin=$(cd "${SITENAV_BIN_DIR:?set SITENAV_BIN_DIR to build/bin}" && pwd)
sample=${1:?usage: sim_cli_test.sh SAMPLE.ifc}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "sim_cli_test: FAIL: $*" >&2; exit 1; }
py=/usr/bin/python3

"$bin/sitenav" sim render --world="$sample" --profile=quadruped --pose=3,7.5,0,0 --out="$dir/q" >"$dir/q.txt" \
  || fail "render: $(cat "$dir/q.txt")"
# PNG header: width, height, bit depth, colour type.
png() { "$py" -c 'import struct,sys; d=open(sys.argv[1],"rb").read(29); print(*struct.unpack(">IIBB", d[16:26]))' "$1"; }
[ "$(png "$dir/q/rgb.png")" = "1280 720 8 2" ] || fail "rgb.png is $(png "$dir/q/rgb.png"), not 1280x720 RGB"
[ "$(png "$dir/q/depth.png")" = "1280 720 16 0" ] || fail "depth.png is $(png "$dir/q/depth.png"), not 16-bit grey"
[ "$(png "$dir/q/semantic.png")" = "1280 720 16 0" ] || fail "semantic.png is not 16-bit grey"
# The ObjectNav agent's camera at 0.88 m looks down the corridor: depth of the bottom centre pixel is
# where the floor is (0.88 m / tan of the half vertical field of view, about 1.42 m).
"$bin/sitenav" sim render --world="$sample" --profile=objectnav_agent --pose=3,7.5,0,0 --out="$dir/o" >/dev/null \
  || fail "objectnav render"
[ "$(png "$dir/o/rgb.png")" = "640 480 8 2" ] || fail "objectnav rgb.png is $(png "$dir/o/rgb.png")"
"$py" - "$dir/o/depth.png" <<'PY' || fail "the floor is not where the camera geometry puts it"
import sys, zlib, struct
data = open(sys.argv[1], 'rb').read()
w, h = struct.unpack('>II', data[16:24])
pos, idat = 8, b''
while pos < len(data):
    n, kind = struct.unpack('>I4s', data[pos:pos + 8])
    if kind == b'IDAT':
        idat += data[pos + 8:pos + 8 + n]
    pos += 12 + n
raw = zlib.decompress(idat)
stride = 1 + 2 * w
rows = []
prev = bytearray(2 * w)
for y in range(h):  # undo PNG filters (bytes per pixel 2)
    f, line = raw[y * stride], bytearray(raw[y * stride + 1:(y + 1) * stride])
    for i in range(len(line)):
        a = line[i - 2] if i >= 2 else 0
        b = prev[i]
        c = prev[i - 2] if i >= 2 else 0
        if f == 1: line[i] = (line[i] + a) & 255
        elif f == 2: line[i] = (line[i] + b) & 255
        elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    rows.append(line)
    prev = line
mm = struct.unpack('>H', bytes(rows[h - 1][2 * (w // 2):2 * (w // 2) + 2]))[0]
assert 1300 <= mm <= 1550, mm
PY

out=$("$bin/sitenav" sim path --world="$sample" --from=6,7.5,0 --to=40,7.5,3.6)
euclid=$(awk '/^euclidean/ {print $2}' <<<"$out")
geo=$(awk '/^geodesic/ {print $2}' <<<"$out")
[ -n "$geo" ] && [ "$geo" != "inf" ] || fail "no path to the first floor: $out"
awk -v g="$geo" -v e="$euclid" 'BEGIN { exit !(g > e + 5) }' || fail "geodesic $geo is not well above euclidean $euclid"

if out=$("$bin/sitenav" sim render --world="$sample" --pose=3,7.5 --out="$dir/x" 2>&1); then fail "a short pose was accepted"; fi
grep -q -- "--pose" <<<"$out" || fail "bad pose error: $out"
if out=$("$bin/sitenav" sim render --world="$sample" --pose=6,0.15,0,0 --out="$dir/x" 2>&1); then
  fail "a pose inside the exterior wall was accepted"
fi
grep -q "INVALID_ARGUMENT" <<<"$out" || fail "pose in a wall: $out"
echo "sim_cli_test: passed"
