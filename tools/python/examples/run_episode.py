#!/usr/bin/python3
"""Runs one inspection episode on a running SiteNav stack and prints its events and metrics.

    tools/stack up
    /usr/bin/python3 tools/python/examples/run_episode.py                       # sample building, H105 -> R230
    /usr/bin/python3 tools/python/examples/run_episode.py --start H105 --target H205 --agent expert
    eval "$(tools/stack env)"   # or SITENAV_<SERVICE>_ADDR=host:port for a compose or remote stack

Exit code: 0 when the episode completed, 1 when it failed or could not run.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import sitenav  # noqa: E402
from sitenav.v1 import orchestrator_pb2, types_pb2  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ifc", default=os.path.join(ROOT, "sim", "scenes", "sample_building.ifc"))
    parser.add_argument("--start", default="H105")
    parser.add_argument("--target", default="R230")
    parser.add_argument("--agent", default="expert", choices=["expert", "vlm", "frontier", "value_map"])
    parser.add_argument("--profile", default="quadruped")
    parser.add_argument("--timeout_s", type=float, default=600)
    parser.add_argument("--steps", action="store_true", help="print every step")
    args = parser.parse_args()

    with sitenav.Stack() as stack:
        stack.wait_until_serving(timeout_s=10)
        building = stack.upload_ifc(args.ifc).building
        print("building %s (%s): %d storeys, %d rooms" % (building.building_id[:12], building.display_name,
                                                         building.stats.storey_count, building.stats.room_count))
        kind = types_pb2.AgentKind.Value("AGENT_KIND_" + args.agent.upper())
        episode_id = None
        for event in stack.run_inspection(building.building_id, args.start, args.target, agent_kind=kind,
                                          robot_profile=args.profile, skip_steps=not args.steps,
                                          timeout_s=args.timeout_s):
            episode_id = event.episode_id
            which = event.WhichOneof("event")
            if which == "state_changed":
                print("state %s %s" % (orchestrator_pb2.EpisodeState.Name(event.state_changed.state),
                                       event.state_changed.message))
            elif which == "route_planned":
                plan = event.route_planned
                print("route %s -> %s: %d candidates, chose %d" % (plan.start_code, plan.target_code,
                                                                  len(plan.candidates), plan.chosen_index))
            elif which == "step":
                step = event.step
                print("step %d: %.2f m to goal" % (step.step_index, step.distance_to_goal_m))
            elif which == "subtask_advanced":
                print("sub-task %d done" % event.subtask_advanced.finished_index)
            elif which == "finished":
                print("finished")
        if episode_id is None:
            print("no events", file=sys.stderr)
            return 1
        episode = stack.get_episode(episode_id)
        m = episode.result.metrics
        print("episode %s: %s" % (episode_id, orchestrator_pb2.EpisodeState.Name(episode.state)))
        print("success %s  SPL %.3f  path %.2f m  geodesic %.2f m  steps %d  collisions %d" % (
            m.success, m.spl, m.path_length_m, m.geodesic_distance_m, m.steps, m.collisions))
        if episode.result.artifacts.top_down_map_path:
            print("top-down map: %s" % episode.result.artifacts.top_down_map_path)
        if episode.state != orchestrator_pb2.EPISODE_STATE_COMPLETED:
            print("error: %s" % episode.result.error, file=sys.stderr)
            return 1
        return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except sitenav.StackError as error:
        print("run_episode: %s" % error, file=sys.stderr)
        sys.exit(1)
