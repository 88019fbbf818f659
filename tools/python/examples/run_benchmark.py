#!/usr/bin/python3
"""Runs one shard of a benchmark (an episode set with one agent) and prints its report.

    /usr/bin/python3 tools/python/examples/run_benchmark.py --episode_set=sample --agent=expert
    /usr/bin/python3 tools/python/examples/run_benchmark.py --episode_set=sample --shard_index=2 --shard_count=4

The Kubernetes benchmark Job (deploy/k8s/components/benchmark) runs this once per index, with
--shard_index from JOB_COMPLETION_INDEX; GetBenchmarkReport over all shard ids merges them.
Every flag can also come from the environment as SITENAV_BENCH_<FLAG> (e.g. SITENAV_BENCH_EPISODE_SET).
Exit code: 0 when the benchmark completed, 1 otherwise.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import sitenav  # noqa: E402
from sitenav.v1 import orchestrator_pb2, types_pb2  # noqa: E402


def env(name, default=None):
    return os.environ.get("SITENAV_BENCH_" + name.upper(), default)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episode_set", default=env("episode_set"), required=env("episode_set") is None)
    parser.add_argument("--agent", default=env("agent", "expert"), choices=["expert", "vlm", "frontier", "value_map"])
    parser.add_argument("--shard_index", type=int, default=int(env("shard_index", os.environ.get("JOB_COMPLETION_INDEX", "0"))))
    parser.add_argument("--shard_count", type=int, default=int(env("shard_count", "1")))
    parser.add_argument("--parallelism", type=int, default=int(env("parallelism", "1")))
    parser.add_argument("--benchmark_id", default=env("benchmark_id", ""),
                        help="prefix of the benchmark id; the shard index is appended (safe to retry)")
    parser.add_argument("--timeout_s", type=float, default=float(env("timeout_s", "86400")))
    args = parser.parse_args()
    if not 0 <= args.shard_index < args.shard_count:
        parser.error("--shard_index must lie in [0, --shard_count)")

    spec = orchestrator_pb2.BenchmarkSpec(
        episode_set_id=args.episode_set, parallelism=args.parallelism,
        agents=[orchestrator_pb2.AgentSpec(kind=types_pb2.AgentKind.Value("AGENT_KIND_" + args.agent.upper()))],
        shard=orchestrator_pb2.ShardSpec(index=args.shard_index, count=args.shard_count))
    benchmark_id = "%s-%d-of-%d" % (args.benchmark_id, args.shard_index, args.shard_count) if args.benchmark_id else ""
    with sitenav.Stack() as stack:
        stack.wait_until_serving(["orchestrator"], timeout_s=60)
        benchmark = stack.create_benchmark(spec, benchmark_id=benchmark_id)
        print("benchmark %s: shard %d of %d of %s" % (benchmark.benchmark_id, args.shard_index, args.shard_count,
                                                     args.episode_set), flush=True)
        state = benchmark.state
        for event in stack.watch_benchmark(benchmark.benchmark_id, min_interval_s=5, timeout_s=args.timeout_s):
            p = event.progress
            state = event.state
            print("%d/%d done, %d running, %d failed, %d succeeded" % (p.done, p.total, p.running, p.failed,
                                                                       p.succeeded), flush=True)
        report = stack.benchmark_report(benchmark.benchmark_id)
        o = report.overall
        print("SR %.3f  SPL %.3f  runs %d  failed runs %d" % (o.success_rate, o.spl, o.run_count, o.failed_run_count))
        if report.csv:
            print(report.csv)
        return 0 if state == orchestrator_pb2.BENCHMARK_STATE_COMPLETED else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except sitenav.StackError as error:
        print("run_benchmark: %s" % error, file=sys.stderr)
        sys.exit(1)
