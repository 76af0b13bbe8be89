# Server settings as environment overrides of its flags (docs/service.md).
apiVersion: v1
kind: ConfigMap
metadata:
  name: opportune
data:
  OPPORTUNE_LISTEN: "0.0.0.0:50051"
  OPPORTUNE_METRICS_LISTEN: "0.0.0.0:9464"
  OPPORTUNE_STORE: "redis://opportune-redis:6379"
  OPPORTUNE_TOKENS: "/etc/opportune/tokens/tokens"
  OPPORTUNE_MAX_MODEL_MB: "512"
  OPPORTUNE_PLAN_CACHE_MB: "8192"
  OPPORTUNE_DRAIN_SECONDS: "20"
  # Keep answering DRAINING (and NOT_SERVING to probes) for two readiness periods
  # after SIGTERM, so the Service drops the pod before its listener closes.
  OPPORTUNE_DRAIN_LINGER_SECONDS: "10"
  # Threads per solve: the default (one per core) counts the node's cores, not the
  # pod's share of them.
  OPPORTUNE_SOLVER_THREADS: "2"
  OPPORTUNE_LOG_JSON: "true"
