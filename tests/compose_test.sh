#!/usr/bin/env bash
# The SiteNav stack in containers, end to end (issue 10): makes the local base image (tools/base-image),
# builds every image of docker-compose.yml, `up -d`, waits until every service is healthy, then against
# the containers: the contract suite (tests/contract/run), one inspection episode through the CLI, one
# from Python (tools/python/examples/run_episode.py), Prometheus' HTTP API (every target up, SiteNav
# series present), the simulator container killed mid-episode (the episode ends FAILED naming the
# simulator; after `start` the next episode succeeds: deploy/tests/compose_outage.py), and finally
# `down -v`, also when a step fails.
#
# Usage: tests/compose_test.sh            (ctest: compose_test, label docker)
# Environment:
#   SITENAV_BUILD_DIR   native build with bin/sitenav and tests/contract_test (default build)
#   SITENAV_BASE_IMAGE  base image (default sitenav/debian:bookworm, made by tools/base-image when missing)
#   SITENAV_COMPOSE     the compose command (default: `docker compose` when it works, else docker-compose)
# Exit codes: 0 passed, 1 failed, 77 skipped (no Docker engine or no compose tool: said on stdout).
# The compose ports are the native defaults (50050-50056, 9090, 9100-9106) on 127.0.0.1: ctest runs this
# test alone (RUN_SERIAL), and a native stack on the default ports must be down (tools/stack down).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${SITENAV_BUILD_DIR:-$root/build}
cli="$build/bin/sitenav"
export SITENAV_BASE_IMAGE=${SITENAV_BASE_IMAGE:-sitenav/debian:bookworm}
export COMPOSE_PROJECT_NAME=${COMPOSE_PROJECT_NAME:-sitenav_ci}
python=/usr/bin/python3

log() { echo "compose_test: $(date +%H:%M:%S) $*"; }
skip() { echo "compose_test: SKIPPED: $*"; exit 77; }
fail() { echo "compose_test: FAILED: $*" >&2; exit 1; }

command -v docker >/dev/null || skip "docker is not installed; the compose stack test needs a Docker engine"
docker info >/dev/null 2>&1 || skip "no Docker engine answers (docker info failed); the compose stack test needs one"
if [ -n "${SITENAV_COMPOSE:-}" ]; then
  read -r -a compose <<<"$SITENAV_COMPOSE"
elif docker compose version >/dev/null 2>&1; then
  compose=(docker compose)
elif command -v docker-compose >/dev/null; then
  compose=(docker-compose)
else
  skip "neither 'docker compose' nor docker-compose is installed"
fi
[ -x "$cli" ] || fail "no $cli: build first (tools/build)"

cd "$root"
dc() { "${compose[@]}" -f "$root/docker-compose.yml" "$@"; }
work=$(mktemp -d "${TMPDIR:-/tmp}/sitenav-compose-test.XXXXXX")
cleanup() {
  local rc=$?
  if [ $rc -ne 0 ] && [ $rc -ne 77 ]; then
    log "logs of the stack (last 40 lines per service):"
    dc ps || true
    dc logs --no-color --tail=40 || true
  fi
  log "down -v"
  dc down -v --remove-orphans >/dev/null 2>&1 || true
  rm -rf "$work"
  exit $rc
}
trap cleanup EXIT

log "compose: ${compose[*]} ($("${compose[@]}" version --short 2>/dev/null || echo '?')); base image $SITENAV_BASE_IMAGE"
if ! docker image inspect "$SITENAV_BASE_IMAGE" >/dev/null 2>&1; then
  log "making the base image"
  "$root/tools/base-image" "$SITENAV_BASE_IMAGE"
fi

start=$SECONDS
log "building the images"
dc build >"$work/build.log" 2>&1 || { tail -n 60 "$work/build.log"; fail "image build failed (log above)"; }
log "images built in $((SECONDS - start)) s"

# A stack left over by an interrupted run holds the ports.
dc down -v --remove-orphans >/dev/null 2>&1 || true
log "up -d"
dc up -d

log "waiting for every service to be healthy"
services=(bim vlm planner mapping trigger sim orchestrator prometheus)
deadline=$((SECONDS + 180))
while :; do
  unhealthy=()
  for s in "${services[@]}"; do
    id=$(dc ps -q "$s")
    [ -n "$id" ] || fail "service $s has no container"
    state=$(docker inspect -f '{{if .State.Health}}{{.State.Health.Status}}{{else}}{{.State.Status}}{{end}}' "$id")
    [ "$state" = healthy ] || unhealthy+=("$s=$state")
  done
  [ ${#unhealthy[@]} -eq 0 ] && break
  [ $SECONDS -lt $deadline ] || fail "not healthy after 180 s: ${unhealthy[*]}"
  sleep 3
done
log "all ${#services[@]} services healthy"

# The host reaches the containers on the native default ports.
for s in orchestrator bim planner mapping vlm trigger sim; do
  unset "SITENAV_${s^^}_ADDR"
done
"$cli" health

log "contract suite against the containers"
"$root/tests/contract/run" --target 127.0.0.1 --build-dir "$build"

log "an inspection episode through the CLI (expert agent, H105 -> H205)"
"$cli" run inspect --building="$root/sim/scenes/sample_building.ifc" --from=H105 --to=H205 --agent=expert \
  --out="$work/cli_episode" | tee "$work/cli_episode.txt"
grep -q '^state  *EPISODE_STATE_COMPLETED$' "$work/cli_episode.txt" || fail "the CLI episode did not complete"
grep -q '^success  *yes$' "$work/cli_episode.txt" || fail "the CLI episode did not succeed"
ls "$work"/cli_episode/map_*.png >/dev/null || fail "the CLI episode wrote no top-down map"

log "an inspection episode from Python (the baseline VLM agent, H105 -> H205)"
"$python" "$root/tools/python/examples/run_episode.py" --start H105 --target H205 --agent vlm | tee "$work/py_episode.txt"
grep -q "^success True" "$work/py_episode.txt" || fail "the Python episode did not succeed"

log "Prometheus: every target up, SiteNav series present"
deadline=$((SECONDS + 90))
while :; do
  if "$python" - "$work" <<'EOF'; then break; fi
import json, sys, urllib.request
def get(path):
    with urllib.request.urlopen("http://127.0.0.1:9090" + path, timeout=5) as r:
        return json.load(r)
targets = get("/api/v1/targets")["data"]["activeTargets"]
down = ["%s=%s" % (t["labels"].get("service", t["scrapeUrl"]), t["health"]) for t in targets if t["health"] != "up"]
series = get("/api/v1/query?query=sitenav_orchestrator_episodes_total%7Bstate%3D%22completed%22%7D")["data"]["result"]
print("prometheus: %d targets, down: %s; sitenav_orchestrator_episodes_total series: %d" % (len(targets), down or "none", len(series)))
sys.exit(0 if len(targets) >= 7 and not down and series else 1)
EOF
  [ $SECONDS -lt $deadline ] || fail "Prometheus does not show every target up with SiteNav series after 90 s"
  sleep 5
done

log "the simulator killed mid-episode, then restarted"
"$python" "$root/deploy/tests/compose_outage.py" --compose "${compose[*]} -f $root/docker-compose.yml"

log "passed in $((SECONDS - start)) s"
