apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: opportune
spec:
  minAvailable: 2
  selector:
    matchLabels: {app: opportune}
