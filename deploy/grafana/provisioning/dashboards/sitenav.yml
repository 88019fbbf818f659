# Grafana dashboard provider for SiteNav (mounted at /etc/grafana/provisioning/dashboards); the JSON
# files are mounted at /var/lib/grafana/dashboards/sitenav.
apiVersion: 1
providers:
  - name: sitenav
    folder: SiteNav
    type: file
    disableDeletion: true
    allowUiUpdates: false
    options:
      path: /var/lib/grafana/dashboards/sitenav
      foldersFromFilesStructure: false
