# Scale on CPU: action updates are CPU-bound (docs/benchmarks.md); solves are bursts.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: opportune
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: opportune}
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
