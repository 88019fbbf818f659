# sitenav-orchestrator: episodes, episode sets and results (persistent volume). gRPC 50050, /metrics 9100 (common/services.h).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: orchestrator
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/part-of: sitenav}
spec:
  replicas: 1
  strategy:
    type: Recreate  # one writer of the data volume
  selector:
    matchLabels: {app.kubernetes.io/name: orchestrator}
  template:
    metadata:
      labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/part-of: sitenav}
    spec:
      # Longer than --shutdown_grace_s (10) plus --drain_delay_s (5): SIGTERM drains, then the pod exits 0.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: orchestrator
          image: sitenav/orchestrator:dev
          imagePullPolicy: IfNotPresent
          ports:
            - {name: grpc, containerPort: 50050, protocol: TCP}
            - {name: metrics, containerPort: 9100, protocol: TCP}
          envFrom:
            - configMapRef: {name: sitenav-config}
          # Native gRPC probes (grpc.health.v1): NOT_SERVING until ready and while draining.
          startupProbe:
            grpc: {port: 50050}
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc: {port: 50050}
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc: {port: 50050}
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests: {cpu: 250m, memory: 512Mi}
            limits: {cpu: "2", memory: 2Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /var/lib/sitenav}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: sitenav-orchestrator-data
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: orchestrator
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/part-of: sitenav}
spec:
  selector: {app.kubernetes.io/name: orchestrator}
  ports:
    - {name: grpc, port: 50050, targetPort: grpc, appProtocol: grpc}
    - {name: metrics, port: 9100, targetPort: metrics, appProtocol: http}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sitenav-orchestrator-data
  labels: {app.kubernetes.io/name: orchestrator, app.kubernetes.io/part-of: sitenav}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 10Gi
