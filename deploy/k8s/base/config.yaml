# Configuration every SiteNav service reads from its environment (SITENAV_<FLAG>); peers by Service name.
apiVersion: v1
kind: ConfigMap
metadata:
  name: sitenav-config
  labels: {app.kubernetes.io/part-of: sitenav}
data:
  SITENAV_LISTEN_HOST: 0.0.0.0
  SITENAV_DATA_DIR: /var/lib/sitenav
  SITENAV_LOG_LEVEL: info
  SITENAV_SHUTDOWN_GRACE_S: "10"
  # NOT_SERVING this long before refusing new calls, so endpoints drop the pod first.
  SITENAV_DRAIN_DELAY_S: "5"
  SITENAV_ORCHESTRATOR_ADDR: orchestrator:50050
  SITENAV_BIM_ADDR: bim:50051
  SITENAV_PLANNER_ADDR: planner:50052
  SITENAV_MAPPING_ADDR: mapping:50053
  SITENAV_VLM_ADDR: vlm:50054
  SITENAV_TRIGGER_ADDR: trigger:50055
  SITENAV_SIM_ADDR: sim:50056
---
# The VLM endpoint of sitenav-vlm; empty = the built-in baseline. The key is the optional Secret
# sitenav-vlm-key (kubectl create secret generic sitenav-vlm-key --from-file=api-key=KEYFILE).
apiVersion: v1
kind: ConfigMap
metadata:
  name: sitenav-vlm-config
  labels: {app.kubernetes.io/part-of: sitenav}
data:
  SITENAV_VLM_BASE_URL: ""
  SITENAV_VLM_MODEL: ""
