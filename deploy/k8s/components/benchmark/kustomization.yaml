# Component: a benchmark as an indexed Job. Each pod runs one shard of the episode set
# (tools/python/examples/run_benchmark.py in the sitenav/client image; shard index = JOB_COMPLETION_INDEX);
# GetBenchmarkReport over the shard ids merges them. Set the episode set, agent and shard count with a
# patch of the ConfigMap below and of the Job's completions (keep completions == SITENAV_BENCH_SHARD_COUNT).
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
resources:
  - benchmark-job.yaml
