# A local multi-replica stack: Redis, three opportune-server replicas on it, nginx
# routing gRPC by session (consistent hash) on localhost:8080.
#   docker compose -f deploy/compose/compose.yaml up --build
#   OPPORTUNE_SERVER=127.0.0.1:8080 build/tools/opportune/opportune status
services:
  redis:
    image: redis:7.0
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "always"]
  opportune-1: &replica
    build: {context: ../.., dockerfile: Dockerfile}
    image: opportune-server:0.1.0
    environment:
      OPPORTUNE_STORE: redis://redis:6379
    depends_on: [redis]
  opportune-2: *replica
  opportune-3: *replica
  nginx:
    image: nginx:1.22
    volumes:
      - ../nginx/opportune.conf:/etc/opportune/opportune.conf:ro
      - ./start-nginx.sh:/start-nginx.sh:ro
    command: ["sh", "/start-nginx.sh", "/etc/opportune/opportune.conf", "/tmp/nginx",
              "0.0.0.0:8080", "opportune-1:50051", "opportune-2:50051", "opportune-3:50051"]
    ports: ["8080:8080"]
    depends_on: [opportune-1, opportune-2, opportune-3]
