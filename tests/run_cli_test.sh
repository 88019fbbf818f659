#!/usr/bin/env bash
# `sitenav run inspect` against the native stack (tools/stack, ports offset by 13000 and its own run
# folder, so a developer's stack is left alone): the sample building is uploaded from its IFC file, the
# expert's inspection H105 -> H205 succeeds, the summary is printed, episode.json and the top-down map
# PNGs land in --out; a bad place code is a FAILED episode naming it; a bad --agent is refused.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${SITENAV_BIN_DIR:-$root/build/bin}
sample=${1:-$root/sim/scenes/sample_building.ifc}
run=$(mktemp -d)
export SITENAV_BIN_DIR=$bin SITENAV_RUN_DIR=$run SITENAV_STACK_PORT_OFFSET=13000 SITENAV_STACK_WAIT_S=30
fail() { echo "run_cli_test: FAIL: $*" >&2; "$root/tools/stack" logs orchestrator 2>/dev/null | tail -n 5 >&2 || true; exit 1; }
cleanup() { "$root/tools/stack" down >/dev/null 2>&1 || true; rm -rf "$run"; }
trap cleanup EXIT

"$root/tools/stack" up >/dev/null || fail "tools/stack up"
eval "$("$root/tools/stack" env)"

out=$("$bin/sitenav" run inspect --building="$sample" --from=H105 --to=H205 --agent=expert --out="$run/ep" 2>"$run/progress.txt") \
  || fail "sitenav run inspect: $out $(tail -n 3 "$run/progress.txt")"
echo "$out"
grep -q '^state  *EPISODE_STATE_COMPLETED$' <<<"$out" || fail "not COMPLETED"
grep -q '^success  *yes$' <<<"$out" || fail "no success"
spl=$(awk '/^SPL/ {print $2}' <<<"$out")
awk -v s="$spl" 'BEGIN { exit !(s > 0.5 && s <= 1) }' || fail "SPL $spl"
steps=$(awk '/^steps/ {print $2}' <<<"$out")
[ "$steps" -gt 10 ] || fail "steps $steps"
grep -q '^path length .* m$' <<<"$out" || fail "no path length"
grep -q '^time .* s wall' <<<"$out" || fail "no time"
grep -q 'step .*distance to goal' "$run/progress.txt" || fail "no progress line: $(head -n 5 "$run/progress.txt")"
grep -q 'EPISODE_STATE_RUNNING' "$run/progress.txt" || fail "no state line in the progress"

# The record and one map per storey (the route climbs to the first floor).
[ -s "$run/ep/episode.json" ] || fail "no episode.json"
/usr/bin/python3 - "$run/ep/episode.json" "$steps" <<'PY' || fail "episode.json does not hold the result"
import json, sys
e = json.load(open(sys.argv[1]))
assert e["state"] == "EPISODE_STATE_COMPLETED", e["state"]
assert e["result"]["metrics"]["success"] is True
assert e["result"]["metrics"]["steps"] == int(sys.argv[2])
assert e["spec"]["start_code"] == "H105" and e["spec"]["target_code"] == "H205"
PY
for png in "$run/ep/map_0.png" "$run/ep/map_1.png"; do
  [ -s "$png" ] || fail "no $png"
  [ "$(head -c 8 "$png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || fail "$png is not a PNG"
  grep -q "^map  *$png$" <<<"$out" || fail "summary does not name $png"
done

# The same building by id, a code that is no space: FAILED with the reason, exit code 1.
id=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["spec"]["building_id"])' "$run/ep/episode.json")
if bad=$("$bin/sitenav" run inspect --building="$id" --from=H105 --to=R999 2>/dev/null); then fail "R999 succeeded"; fi
grep -q '^state  *EPISODE_STATE_FAILED$' <<<"$bad" || fail "R999: $bad"
grep -q 'EPISODE_ERROR_REASON_INVALID_EPISODE.*R999' <<<"$bad" || fail "R999 error: $bad"

if err=$("$bin/sitenav" run inspect --building="$id" --from=H105 --to=H205 --agent=bogus 2>&1); then fail "--agent=bogus accepted"; fi
grep -q -- "--agent" <<<"$err" || fail "bad agent: $err"
echo "run_cli_test: passed"
