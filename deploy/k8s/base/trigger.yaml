# sitenav-trigger: per-episode trigger state. gRPC 50055, /metrics 9105 (common/services.h).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: trigger
  labels: {app.kubernetes.io/name: trigger, app.kubernetes.io/part-of: sitenav}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: trigger}
  template:
    metadata:
      labels: {app.kubernetes.io/name: trigger, app.kubernetes.io/part-of: sitenav}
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
        - name: trigger
          image: sitenav/trigger:dev
          imagePullPolicy: IfNotPresent
          ports:
            - {name: grpc, containerPort: 50055, protocol: TCP}
            - {name: metrics, containerPort: 9105, protocol: TCP}
          envFrom:
            - configMapRef: {name: sitenav-config}
          # Native gRPC probes (grpc.health.v1): NOT_SERVING until ready and while draining.
          startupProbe:
            grpc: {port: 50055}
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc: {port: 50055}
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc: {port: 50055}
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests: {cpu: 100m, memory: 128Mi}
            limits: {cpu: "1", memory: 512Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /var/lib/sitenav}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: trigger
  labels: {app.kubernetes.io/name: trigger, app.kubernetes.io/part-of: sitenav}
spec:
  selector: {app.kubernetes.io/name: trigger}
  ports:
    - {name: grpc, port: 50055, targetPort: grpc, appProtocol: grpc}
    - {name: metrics, port: 9105, targetPort: metrics, appProtocol: http}
