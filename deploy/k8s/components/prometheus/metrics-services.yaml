# Headless Services, one per SiteNav service: DNS SRV records _metrics._tcp.<service>-metrics list every
# pod's /metrics address, so Prometheus scrapes each replica (Debian's Prometheus has DNS discovery but
# no Kubernetes discovery).
---
apiVersion: v1
kind: Service
metadata:
  name: orchestrator-metrics
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: orchestrator}
  ports:
    - {name: metrics, port: 9100, targetPort: metrics}
---
apiVersion: v1
kind: Service
metadata:
  name: bim-metrics
  labels: {app.kubernetes.io/name: bim, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: bim}
  ports:
    - {name: metrics, port: 9101, targetPort: metrics}
---
apiVersion: v1
kind: Service
metadata:
  name: planner-metrics
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: planner}
  ports:
    - {name: metrics, port: 9102, targetPort: metrics}
---
apiVersion: v1
kind: Service
metadata:
  name: mapping-metrics
  labels: {app.kubernetes.io/name: mapping, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: mapping}
  ports:
    - {name: metrics, port: 9103, targetPort: metrics}
---
apiVersion: v1
kind: Service
metadata:
  name: vlm-metrics
  labels: {app.kubernetes.io/name: vlm, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: vlm}
  ports:
    - {name: metrics, port: 9104, targetPort: metrics}
---
apiVersion: v1
kind: Service
metadata:
  name: trigger-metrics
  labels: {app.kubernetes.io/name: trigger, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: trigger}
  ports:
    - {name: metrics, port: 9105, targetPort: metrics}
---
apiVersion: v1
kind: Service
metadata:
  name: sim-metrics
  labels: {app.kubernetes.io/name: sim, app.kubernetes.io/component: monitoring}
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app.kubernetes.io/name: sim}
  ports:
    - {name: metrics, port: 9106, targetPort: metrics}
