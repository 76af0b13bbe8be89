# Redis for the compose stack, from Debian slim (no image registry needed): the same
# durability settings as deploy/k8s/redis.yaml (append-only file, fsync always).
FROM debian:12-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends redis-server \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/* /var/log/apt /var/log/dpkg.log
USER redis
WORKDIR /var/lib/redis
VOLUME /var/lib/redis
EXPOSE 6379
CMD ["redis-server", "--bind", "0.0.0.0", "--protected-mode", "no", \
     "--appendonly", "yes", "--appendfsync", "always", "--dir", "/var/lib/redis"]
