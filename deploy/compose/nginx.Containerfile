# nginx for the compose stack, from Debian slim (no image registry needed), with
# deploy/nginx/opportune.conf rendered by start-nginx.sh at start (context: deploy/).
FROM debian:12-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends nginx \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/* /var/log/apt /var/log/dpkg.log
COPY nginx/opportune.conf /etc/opportune/opportune.conf
COPY compose/start-nginx.sh /usr/local/bin/start-nginx.sh
USER www-data
EXPOSE 8080
