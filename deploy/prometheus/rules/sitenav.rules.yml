# Alert rules for a SiteNav stack (compose and Kubernetes alike: they select job="sitenav").
# Check: promtool check rules deploy/prometheus/rules/sitenav.rules.yml
#        promtool test rules deploy/prometheus/tests/sitenav.rules.test.yml
groups:
  - name: sitenav.availability
    rules:
      - alert: SitenavServiceDown
        expr: up{job="sitenav"} == 0
        for: 1m
        labels: {severity: critical}
        annotations:
          summary: "SiteNav {{ $labels.service }} is down"
          description: "Prometheus cannot scrape {{ $labels.instance }} ({{ $labels.service }}) for 1 minute."
      - alert: SitenavServiceNotServing
        expr: sitenav_service_serving{job="sitenav"} == 0
        for: 2m
        labels: {severity: warning}
        annotations:
          summary: "SiteNav {{ $labels.service }} reports NOT_SERVING"
          description: "{{ $labels.service }} has answered NOT_SERVING on grpc.health.v1 for 2 minutes (starting, draining or stuck)."

  - name: sitenav.errors
    rules:
      # Server-side failures only: codes that say the caller was wrong (InvalidArgument, NotFound,
      # FailedPrecondition, AlreadyExists, Unimplemented, Canceled ...) are not the service's errors.
      - record: sitenav:grpc_server_error_ratio:rate5m
        expr: |
          sum by (service) (rate(grpc_server_handled_total{job="sitenav", grpc_code=~"Unknown|DeadlineExceeded|ResourceExhausted|Internal|Unavailable|DataLoss"}[5m]))
            /
          sum by (service) (rate(grpc_server_handled_total{job="sitenav"}[5m]))
      - alert: SitenavHighErrorRatio
        expr: sitenav:grpc_server_error_ratio:rate5m > 0.05
        for: 5m
        labels: {severity: warning}
        annotations:
          summary: "SiteNav {{ $labels.service }}: {{ $value | humanizePercentage }} of calls fail"
          description: "More than 5% of {{ $labels.service }}'s gRPC calls ended Unknown, DeadlineExceeded, ResourceExhausted, Internal, Unavailable or DataLoss over 5 minutes."

  - name: sitenav.vlm
    rules:
      - record: sitenav:vlm_call_seconds:p95_5m
        expr: histogram_quantile(0.95, sum by (le, task) (rate(sitenav_vlm_call_seconds_bucket{job="sitenav"}[5m])))
      - alert: SitenavVlmSlow
        expr: sitenav:vlm_call_seconds:p95_5m > 10
        for: 10m
        labels: {severity: warning}
        annotations:
          summary: "VLM {{ $labels.task }} calls are slow (p95 {{ $value | humanizeDuration }})"
          description: "The 95th percentile of sitenav-vlm's {{ $labels.task }} calls has been above 10 s for 10 minutes (endpoint overloaded, or retries)."
      - alert: SitenavVlmParseFailures
        expr: |
          sum by (task) (rate(sitenav_vlm_parse_failures_total{job="sitenav"}[10m]))
            /
          sum by (task) (rate(sitenav_vlm_calls_total{job="sitenav"}[10m])) > 0.2
        for: 10m
        labels: {severity: warning}
        annotations:
          summary: "VLM {{ $labels.task }}: {{ $value | humanizePercentage }} of replies rejected"
          description: "More than 20% of the model's {{ $labels.task }} replies failed parsing or validation over 10 minutes (wrong model or prompt)."
