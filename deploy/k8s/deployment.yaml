# Replicas of opportune-server on the shared Redis store: any replica can adopt any
# session, so pods can come and go (the proxy hashes sessions onto them).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: opportune
  labels: {app: opportune}
spec:
  replicas: 3
  selector:
    matchLabels: {app: opportune}
  template:
    metadata:
      labels: {app: opportune}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      terminationGracePeriodSeconds: 30  # > OPPORTUNE_DRAIN_SECONDS
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: opportune-server
          image: opportune-server:0.1.0
          envFrom:
            - configMapRef: {name: opportune}
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          readinessProbe:  # NOT_SERVING while draining: taken out of the Service
            grpc: {port: 50051, service: opportune.v1.Planner}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50051}
            initialDelaySeconds: 10
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "1", memory: 2Gi}
            limits: {memory: 20Gi}
          volumeMounts:
            - {name: tokens, mountPath: /etc/opportune/tokens, readOnly: true}
      volumes:
        - name: tokens
          secret: {secretName: opportune-tokens}
