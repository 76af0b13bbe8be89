# A local multi-replica stack: Redis, three opportune-server replicas on it, nginx
# routing gRPC by session (consistent hash) on 127.0.0.1:8080. With podman
# (deploy/README.md has the flags for restricted hosts):
#   podman build --format docker -t localhost/opportune:latest .
#   podman-compose -f deploy/compose/compose.yaml up -d
#   build/tools/opportune/opportune status --server 127.0.0.1:8080
# Redis and nginx images are built here from Debian slim (Containerfiles next to this
# file): no image registry is needed.
services:
  redis:
    build: {context: ., dockerfile: redis.Containerfile}
    image: localhost/opportune-redis:7.0
    volumes: ["redis-data:/var/lib/redis"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
  opportune-1: &replica
    image: ${OPPORTUNE_IMAGE:-localhost/opportune:latest}
    build: {context: ../.., dockerfile: Dockerfile}
    environment:
      OPPORTUNE_STORE: redis://redis:6379
    depends_on: [redis]
    read_only: true
  opportune-2: *replica
  opportune-3: *replica
  nginx:
    build: {context: .., dockerfile: compose/nginx.Containerfile}
    image: localhost/opportune-nginx:1.22
    command: ["start-nginx.sh", "/etc/opportune/opportune.conf", "/tmp/nginx",
              "0.0.0.0:8080", "opportune-1:50051", "opportune-2:50051", "opportune-3:50051"]
    ports: ["127.0.0.1:${OPPORTUNE_PROXY_PORT:-8080}:8080"]
    depends_on: [opportune-1, opportune-2, opportune-3]
volumes:
  redis-data:
