#!/bin/sh
# Renders deploy/nginx/opportune.conf and runs nginx in the foreground.
#   start-nginx.sh TEMPLATE DIR LISTEN REPLICA...     e.g.
#   start-nginx.sh deploy/nginx/opportune.conf /tmp/nginx 127.0.0.1:8080 127.0.0.1:50051 127.0.0.1:50052
# The same rendering as tests/server/failover_test.cc does.
set -eu
template=$1 dir=$2 listen=$3
shift 3
mkdir -p "$dir"
upstreams=""
for replica in "$@"; do
  upstreams="$upstreams server $replica max_fails=1 fail_timeout=2s;"
done
sed -e "s|@DIR@|$dir|g" -e "s|@LISTEN@|$listen|g" -e "s|@UPSTREAMS@|$upstreams|g" \
  "$template" > "$dir/nginx.conf"
exec nginx -p "$dir" -c "$dir/nginx.conf" -e "$dir/nginx-stderr.log"
