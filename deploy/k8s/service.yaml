# Headless: the L7 proxy (deploy/envoy) resolves every pod and hashes sessions onto
# them itself; a ClusterIP would balance connections, not sessions.
apiVersion: v1
kind: Service
metadata:
  name: opportune
spec:
  clusterIP: None
  selector: {app: opportune}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, appProtocol: kubernetes.io/h2c}
    - {name: metrics, port: 9464, targetPort: metrics}
