# Scrape the pod's "metrics" port at /metrics.
- op: add
  path: /spec/template/metadata/annotations
  value:
    prometheus.io/scrape: "true"
    prometheus.io/port: metrics
    prometheus.io/path: /metrics
