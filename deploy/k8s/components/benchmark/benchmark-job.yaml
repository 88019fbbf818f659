apiVersion: v1
kind: ConfigMap
metadata:
  name: sitenav-benchmark
data:
  SITENAV_BENCH_EPISODE_SET: sample
  SITENAV_BENCH_AGENT: expert
  SITENAV_BENCH_SHARD_COUNT: "4"
  SITENAV_BENCH_PARALLELISM: "1"
  SITENAV_BENCH_BENCHMARK_ID: sitenav-benchmark
---
apiVersion: batch/v1
kind: Job
metadata:
  name: sitenav-benchmark
  labels: {app.kubernetes.io/name: sitenav-benchmark, app.kubernetes.io/component: benchmark}
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 2
  backoffLimit: 8
  template:
    metadata:
      labels: {app.kubernetes.io/name: sitenav-benchmark, app.kubernetes.io/component: benchmark}
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: shard
          image: sitenav/client:dev
          imagePullPolicy: IfNotPresent
          args: [examples/run_benchmark.py]
          envFrom:
            - configMapRef: {name: sitenav-config}
            - configMapRef: {name: sitenav-benchmark}
          resources:
            requests: {cpu: 50m, memory: 64Mi}
            limits: {cpu: 500m, memory: 256Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tmp
          emptyDir: {}
