#!/usr/bin/env bash
# `sitenav sets generate` against the native stack (tools/stack, ports offset by 13200, its own run
# folder): a set of the three task kinds on the sample building lands in --out as an episode set file
# with the counts asked for, clutter in the ObjectNav episodes only, their goals several view points;
# `sets export` of the cluttered part gives the same ObjectNav episodes; missing or bad flags are refused
# naming the flag.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=support/native_stack.sh
source "$root/tests/support/native_stack.sh" sets_cli_test 13200 "$@"
building=$("$bin/sitenav" bim ingest "$sample" --server=bim --out="$run/building" | grep -oE 'building [0-9a-f]{64}' | head -n 1 | cut -d' ' -f2)
[ -n "$building" ] || fail "no building id from sitenav bim ingest"

out=$("$bin/sitenav" sets generate --building="$building" --inspection=2 --objectnav=2 --landair=2 --seed=4 \
  --clutter_seed=5 --out="$run/set.json" 2>&1) || fail "sets generate: $out"
echo "$out"
id=gen-${building:0:12}-s4-2-2-2-c5
grep -q "^episode set  $id (6 episodes, from $id-scene and $id-clutter)" <<<"$out" || fail "summary: $out"
/usr/bin/python3 - "$run/set.json" "$building" <<'PY' || fail "set.json"
import collections, json, sys
s = json.load(open(sys.argv[1]))
tasks = collections.Counter(e["task"] for e in s["episodes"])
assert tasks == {"inspection_route": 2, "object_nav": 2, "land_air_point_goal": 2}, tasks
for e in s["episodes"]:
    assert e["building_id"] == sys.argv[2], e["building_id"]
    if e["task"] == "object_nav":
        assert e["clutter"]["enabled"] and e["clutter"]["layout_seed"] == 5, e.get("clutter")
        assert e["object_category"] and len(e["goals"]) >= 2, e["goals"]
        assert all(g["object_category"] == e["object_category"] for g in e["goals"])
    else:
        assert not e.get("clutter", {}).get("enabled"), e["episode_id"]
PY

"$bin/sitenav" sets export "$id-clutter" --out="$run/clutter.json" >/dev/null || fail "sets export"
/usr/bin/python3 - "$run/set.json" "$run/clutter.json" <<'PY' || fail "the exported cluttered part differs from the file's ObjectNav episodes"
import json, sys
merged = [e for e in json.load(open(sys.argv[1]))["episodes"] if e["task"] == "object_nav"]
part = json.load(open(sys.argv[2]))["episodes"]
assert merged == part, (len(merged), len(part))
PY

check_refused() {  # expected text, then the command's arguments
  local want=$1 err
  shift
  if err=$("$bin/sitenav" sets "$@" 2>&1); then fail "sets $* accepted"; fi
  grep -q -- "$want" <<<"$err" || fail "sets $*: $err"
}
check_refused "--building" generate --objectnav=1 --out="$run/x.json"
check_refused "no building id" generate --building=nope --objectnav=1 --out="$run/x.json"
check_refused "at least one count" generate --building="$building" --out="$run/x.json"
check_refused "--out" generate --building="$building" --objectnav=1
check_refused "unknown subcommand" frobnicate
check_refused "NOT_FOUND" export no-such-set --out="$run/x.json"
echo "sets_cli_test: passed"
