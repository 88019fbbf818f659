#!/usr/bin/env bash
# `sitenav run inspect` against the native stack (tools/stack, ports offset by 13000 and its own run
# folder, so a developer's stack is left alone): the sample building is uploaded from its IFC file, the
# expert's inspection H105 -> H205 succeeds, the summary is printed, episode.json and the top-down map
# PNGs land in --out; with --record_dataset its frames and actions are exported in seed 004's layout
# under the orchestrator's data folder; a bad place code is a FAILED episode naming it; a bad --agent is
# refused; the stack's sitenav-sim killed mid-episode ends the episode FAILED naming sim, and once
# `tools/stack up` has restarted it the next episode succeeds.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=support/native_stack.sh
source "$root/tests/support/native_stack.sh" run_cli_test 13000 "$@"

out=$("$bin/sitenav" run inspect --building="$sample" --from=H105 --to=H205 --agent=expert --out="$run/ep" --record_dataset 2>"$run/progress.txt") \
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

# The dataset: one line per action in actions.txt, one PNG and one .npy per action.
ep_id=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["episode_id"])' "$run/ep/episode.json")
grep -q "^dataset  *datasets/$ep_id ($steps frames" <<<"$out" || fail "summary does not name the dataset: $out"
ds=$(find "$run/data" -type d -path "*/datasets/$ep_id/$ep_id" | head -n 1)
[ -n "$ds" ] || fail "no dataset folder datasets/$ep_id/$ep_id under $run/data"
[ "$(wc -l <"$ds/actions.txt")" -eq "$steps" ] || fail "actions.txt has $(wc -l <"$ds/actions.txt") lines, not $steps"
[ "$(tail -n 1 "$ds/actions.txt")" = "Stop" ] || fail "the last action is not Stop"
[ "$(ls "$ds/rgbs" | wc -l)" -eq "$steps" ] || fail "$(ls "$ds/rgbs" | wc -l) RGB frames, not $steps"
[ "$(ls "$ds/depths" | wc -l)" -eq "$steps" ] || fail "$(ls "$ds/depths" | wc -l) depth frames, not $steps"
[ "$(head -c 8 "$ds/rgbs/rgb_0.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || fail "rgb_0.png is not a PNG"
head -c 128 "$ds/depths/depth_0.npy" | grep -aq "'descr': '<f4'" || fail "depth_0.npy is not float32 NumPy"
grep -q "inspect H205 starting from H105" "$ds/instruction.txt" || fail "instruction: $(cat "$ds/instruction.txt")"

# The same building by id, a code that is no space: FAILED with the reason, exit code 1.
id=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["spec"]["building_id"])' "$run/ep/episode.json")
if bad=$("$bin/sitenav" run inspect --building="$id" --from=H105 --to=R999 2>/dev/null); then fail "R999 succeeded"; fi
grep -q '^state  *EPISODE_STATE_FAILED$' <<<"$bad" || fail "R999: $bad"
grep -q 'EPISODE_ERROR_REASON_INVALID_EPISODE.*R999' <<<"$bad" || fail "R999 error: $bad"

if err=$("$bin/sitenav" run inspect --building="$id" --from=H105 --to=H205 --agent=bogus 2>&1); then fail "--agent=bogus accepted"; fi
grep -q -- "--agent" <<<"$err" || fail "bad agent: $err"
# The simulator killed mid-episode (SIGKILL at step 26): FAILED naming sim, exit code 1; restarted, the
# next episode succeeds.
"$bin/sitenav" run inspect --building="$id" --from=H105 --to=H205 >"$run/killed.txt" 2>"$run/killed_progress.txt" &
runner=$!
for _ in $(seq 1 1200); do
  grep -q '^step *26 ' "$run/killed_progress.txt" && break
  sleep 0.05
done
grep -q '^step *26 ' "$run/killed_progress.txt" || fail "no step 26 before the kill: $(tail -n 3 "$run/killed_progress.txt")"
sim_pid=$(<"$run/pids/sim.pid")
kill -KILL "$sim_pid"
if wait "$runner"; then fail "the episode survived its simulator: $(cat "$run/killed.txt")"; fi
grep -q '^state  *EPISODE_STATE_FAILED$' "$run/killed.txt" || fail "killed sim: $(cat "$run/killed.txt")"
grep -q 'EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE (sim)' "$run/killed.txt" || fail "killed sim error: $(cat "$run/killed.txt")"
# Until it is reaped `tools/stack up` would take it for running.
for _ in $(seq 1 200); do kill -0 "$sim_pid" 2>/dev/null || break; sleep 0.05; done
"$root/tools/stack" up >/dev/null || fail "tools/stack up after the kill"
after=$("$bin/sitenav" run inspect --building="$id" --from=H105 --to=H205 2>/dev/null) || fail "after the restart: $after"
grep -q '^success  *yes$' <<<"$after" || fail "after the restart: $after"
echo "run_cli_test: passed"
