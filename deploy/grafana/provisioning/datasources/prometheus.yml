# Grafana data source for SiteNav (mounted at /etc/grafana/provisioning/datasources).
apiVersion: 1
datasources:
  - name: Prometheus
    uid: sitenav-prometheus
    type: prometheus
    access: proxy
    url: ${SITENAV_PROMETHEUS_URL}
    isDefault: true
    editable: false
    jsonData:
      timeInterval: 15s
