# The shared session store. Append-only file with fsync every write, so an update the
# server acknowledged survives a Redis restart too. One instance; for more, use a
# managed Redis or Sentinel and point OPPORTUNE_STORE at it.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: opportune-redis
spec:
  serviceName: opportune-redis
  replicas: 1
  selector:
    matchLabels: {app: opportune-redis}
  template:
    metadata:
      labels: {app: opportune-redis}
    spec:
      containers:
        - name: redis
          image: redis:7.0
          args: ["--appendonly", "yes", "--appendfsync", "always"]
          ports: [{name: redis, containerPort: 6379}]
          readinessProbe:
            exec: {command: ["redis-cli", "ping"]}
          volumeMounts: [{name: data, mountPath: /data}]
  volumeClaimTemplates:
    - metadata: {name: data}
      spec:
        accessModes: [ReadWriteOnce]
        resources: {requests: {storage: 20Gi}}
---
apiVersion: v1
kind: Service
metadata:
  name: opportune-redis
spec:
  selector: {app: opportune-redis}
  ports: [{name: redis, port: 6379}]
