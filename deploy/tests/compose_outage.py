#!/usr/bin/python3
"""The simulator container killed mid-episode on a compose stack (tests/compose_test.sh runs this).

An inspection episode (the VLM agent on the built-in baseline, H105 -> R230: both storeys, a few hundred
steps and a VLM call every few) is started; once it has taken steps the simulator's container is killed
(`docker kill`: the process gets SIGKILL, as in a crash). The episode must end FAILED with an error naming the
simulator (not hang, not COMPLETED); after `start sim` and the simulator SERVING again, the next episode
must complete with success.

    deploy/tests/compose_outage.py --compose "docker-compose -f docker-compose.yml"
Services are found at SITENAV_<SERVICE>_ADDR, else 127.0.0.1 with the default ports (the compose stack
publishes them). Exit code 0 when all held, 1 otherwise (the reason on stderr).
"""

import argparse
import os
import shlex
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "python"))
import sitenav  # noqa: E402
from sitenav.v1 import orchestrator_pb2, types_pb2  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SAMPLE = os.path.join(ROOT, "sim", "scenes", "sample_building.ifc")
STEPS_BEFORE_KILL = 5
EPISODE_TIMEOUT_S = 300


def sh(*argv):
    print("compose_outage: $ %s" % " ".join(argv), flush=True)
    return subprocess.run(argv, check=True, timeout=120, capture_output=True, text=True).stdout.strip()


def run(stack, building_id, agent_kind, on_step=None):
    """Runs H105 -> R230; calls on_step(step_index) per step; returns the final Episode."""
    episode_id = None
    for event in stack.run_inspection(building_id, "H105", "R230", agent_kind=agent_kind,
                                      timeout_s=EPISODE_TIMEOUT_S):
        episode_id = event.episode_id
        if on_step and event.WhichOneof("event") == "step":
            on_step(event.step.step_index)
    if episode_id is None:
        raise AssertionError("the episode produced no events")
    return stack.get_episode(episode_id)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--compose", required=True, help="the compose command with its -f FILE")
    args = parser.parse_args()

    with sitenav.Stack(timeout_s=30) as stack:
        stack.wait_until_serving(timeout_s=30)
        building_id = stack.upload_ifc(SAMPLE).building.building_id
        sim_container = sh(*shlex.split(args.compose), "ps", "-q", "sim")
        if not sim_container:
            raise AssertionError("the compose stack has no sim container")

        killed = []

        def kill_once(step_index):
            if not killed and step_index >= STEPS_BEFORE_KILL:
                sh("docker", "kill", sim_container)
                killed.append(time.monotonic())

        started = time.monotonic()
        episode = run(stack, building_id, types_pb2.AGENT_KIND_VLM, on_step=kill_once)
        state = orchestrator_pb2.EpisodeState.Name(episode.state)
        error = episode.result.error
        print("compose_outage: with the simulator killed: %s after %.1f s; error %s service=%r: %s" % (
            state, time.monotonic() - started, orchestrator_pb2.EpisodeErrorReason.Name(error.reason),
            error.service, error.message), flush=True)
        if not killed:
            raise AssertionError("the episode ended before step %d; nothing was killed" % STEPS_BEFORE_KILL)
        if episode.state != orchestrator_pb2.EPISODE_STATE_FAILED:
            raise AssertionError("expected EPISODE_STATE_FAILED with the simulator gone, got %s" % state)
        if error.service != "sim":
            raise AssertionError("the error does not name the simulator: service=%r message=%r" % (
                error.service, error.message))
        if time.monotonic() - killed[0] > 120:
            raise AssertionError("the episode took more than 120 s to fail after the kill")

        sh("docker", "start", sim_container)
        stack.wait_until_serving(names=["sim"], timeout_s=60)
        episode = run(stack, building_id, types_pb2.AGENT_KIND_VLM)
        state = orchestrator_pb2.EpisodeState.Name(episode.state)
        m = episode.result.metrics
        print("compose_outage: after the restart: %s, success %s, SPL %.3f, %d steps" % (
            state, m.success, m.spl, m.steps), flush=True)
        if episode.state != orchestrator_pb2.EPISODE_STATE_COMPLETED or not m.success:
            raise AssertionError("the episode after the restart did not succeed: %s %s" % (
                state, episode.result.error.message))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (AssertionError, sitenav.StackError, subprocess.SubprocessError) as failure:
        print("compose_outage: FAILED: %s" % failure, file=sys.stderr)
        sys.exit(1)
