# Bearer tokens, one `TOKEN TENANT` per line. Replace before applying (or create the
# secret from a file: kubectl create secret generic opportune-tokens --from-file=tokens).
apiVersion: v1
kind: Secret
metadata:
  name: opportune-tokens
type: Opaque
stringData:
  tokens: |
    change-me-fleet-a fleet-a
    change-me-fleet-b fleet-b
