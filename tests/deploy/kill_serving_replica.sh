#!/usr/bin/env bash
# Kills (SIGKILL) the first of the given replica containers that has action streams
# open (`opportune status` inside it: "open streams: N"). Fails if none has.
set -euo pipefail
for c in "$@"; do
  open=$(podman exec "$c" opportune status --server 127.0.0.1:50051 2>/dev/null |
         sed -n 's/.*open streams: \([0-9]*\).*/\1/p')
  if [[ ${open:-0} -gt 0 ]]; then
    podman kill --signal KILL "$c" >/dev/null
    echo "killed $c ($open open streams)"
    exit 0
  fi
done
echo "no replica of $* has open streams" >&2
exit 1
