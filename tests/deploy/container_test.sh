#!/usr/bin/env bash
# The image and the local cluster, built and run for real with podman, on loopback:
#   container_test.sh SOURCE_DIR BUILD_DIR
# 1. the base images (made with debootstrap when missing) and the image, built from a
#    clean export of the checkout with deploy/README.md's command; its size;
# 2. one container (SQLite store on a named volume, read-only root file system):
#    healthy, `opportune health` from the host, the running example planned through the
#    C++ client exactly as the offline planner plans it;
# 3. persistence: a fleet streams, the container is killed (SIGKILL) mid-stream, a new
#    container on the same volume has every acknowledged update, none twice;
# 4. drain: `podman stop` (SIGTERM) while a stream is open: the stream ends UNAVAILABLE
#    with reason DRAINING and the server exits 0 by itself (not killed at the timeout);
# 5. the compose stack (Redis, three replicas, nginx): healthy, a fleet streams through
#    the proxy, the replica serving it is killed, the fleet finishes, nothing lost or
#    applied twice.
# If podman cannot run here the test fails with the reason: it never skips.
set -euo pipefail
root=$(cd "$1" && pwd)
build=$(cd "$2" && pwd)
client_test=$build/tests/container_client_test
cli=$build/tools/opportune/opportune
source "$root/scripts/container-env.sh"

run_id=opportune-test-$$
work=$(mktemp -d "/tmp/$run_id.XXXXXX")
project=${run_id//-/}
image=localhost/opportune:test-$$
deps_image=localhost/opportune-build-deps:latest  # kept: the packages' layer, cached
compose=(podman-compose -p "$project" -f "$root/deploy/compose/compose.yaml"
         --podman-build-args="${CONTAINER_BUILD_FLAGS[*]}")
started=$SECONDS

# Removes what the test made: its containers with their anonymous volumes (the image's
# VOLUME in each compose replica), its named volumes, its image, and the build stage
# the image was built from (about 3 GB a run, kept as an untagged image otherwise).
# Build stages are the untagged images that appeared while this test built; the
# packages' stage stays, tagged, as the next build's cache.
dangling() { podman images -q --no-trunc --filter dangling=true 2>/dev/null | sort; }
cleanup() {
  set +e
  podman rm -f -v -t 0 "$run_id-one" "$run_id-two" "$run_id-three" >/dev/null 2>&1
  podman ps -aq --filter "label=io.podman.compose.project=$project" |
    xargs -r podman rm -f -v -t 0 >/dev/null 2>&1
  "${compose[@]}" down >/dev/null 2>&1
  podman volume rm -f "$run_id-data" "${project}_redis-data" >/dev/null 2>&1
  podman rmi -f "$image" >/dev/null 2>&1
  if [[ -e $work/dangling-before ]]; then
    comm -13 "$work/dangling-before" <(dangling) | xargs -r podman rmi >/dev/null 2>&1
  fi
  rm -rf "$work"
}
trap cleanup EXIT

step() { echo "== $((SECONDS - started)) s: $*"; }
fail() { echo "container_test: FAIL: $*" >&2; exit 1; }
free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
# Waits (at most 60 s) until the container's HEALTHCHECK passes.
wait_healthy() {
  local i
  for ((i = 0; i < 120; ++i)); do
    if podman healthcheck run "$1" >/dev/null 2>&1; then return 0; fi
    if [[ $(podman inspect "$1" --format '{{.State.Running}}' 2>/dev/null) != true ]]; then
      podman logs "$1" 2>&1 | tail -20 >&2
      fail "container $1 stopped before it was healthy"
    fi
    sleep 0.5
  done
  podman logs "$1" 2>&1 | tail -20 >&2
  fail "container $1 not healthy within 60 s"
}
wait_file() {  # FILE PID: until FILE exists (at most 60 s) while PID runs
  local i
  for ((i = 0; i < 600; ++i)); do
    [[ -e $1 ]] && return 0
    kill -0 "$2" 2>/dev/null || return 1
    sleep 0.1
  done
  return 1
}
phase() {  # TEST_NAME SERVER [ENV=VALUE...]: one phase of container_client_test
  local name=$1 server=$2
  shift 2
  env OPPORTUNE_TEST_SERVER="$server" OPPORTUNE_TEST_DIR="$work" "$@" \
    "$client_test" --gtest_filter="ContainerTest.$name" --gtest_brief=1
}
run_server() {  # NAME PORT: a server container on the data volume, read-only root
  podman run -d --name "$1" "${CONTAINER_RUN_FLAGS[@]}" --read-only \
    -p "127.0.0.1:$2:50051" -v "$run_id-data:/var/lib/opportune" \
    -e OPPORTUNE_DRAIN_LINGER_SECONDS=0 "$image" >/dev/null
  wait_healthy "$1"
}

[[ -x $client_test && -x $cli ]] || fail "build $client_test and $cli first"
step "the engine and the base images"
command -v podman >/dev/null || fail "podman is not installed (scripts/install-deps.sh installs it)"
container_base_images || fail "the base images could not be made"
reason=$(container_check) || fail "$reason"

step "the image, from a clean export of the checkout (deploy/README.md)"
mkdir "$work/src"
git -C "$root" ls-files -z -co --exclude-standard |
  (cd "$root" && tar --null -T - --ignore-failed-read -c 2>/dev/null) | tar -x -C "$work/src"
build_started=$SECONDS
dangling > "$work/dangling-before"
podman build "${CONTAINER_BUILD_FLAGS[@]}" --target build-deps -t "$deps_image" "$work/src" \
  > "$work/build.log" 2>&1 &&
  podman build "${CONTAINER_BUILD_FLAGS[@]}" -t "$image" "$work/src" >> "$work/build.log" 2>&1 ||
  { tail -30 "$work/build.log" >&2; fail "podman build failed"; }
size=$(podman image inspect "$image" --format '{{.Size}}')
echo "image built in $((SECONDS - build_started)) s: $((size / 1000000)) MB"
((size < 150000000)) || fail "the runtime image is $((size / 1000000)) MB (budget: 150 MB)"
[[ $(podman image inspect "$image" --format '{{.Config.User}}') == opportune ]] ||
  fail "the image does not run as the opportune user"
[[ -n $(podman image inspect "$image" --format '{{.Config.Healthcheck}}') ]] ||
  fail "the image has no HEALTHCHECK (built without --format docker?)"

step "one container: health, and the running example as the offline planner plans it"
podman volume create "$run_id-data" >/dev/null
port=$(free_port)
run_server "$run_id-one" "$port"
"$cli" health --server "127.0.0.1:$port" || fail "opportune health failed"
phase PlansTheRunningExampleLikeTheOfflinePlanner "127.0.0.1:$port"

step "persistence: SIGKILL while a fleet streams, then a new container on the volume"
phase StreamsAFleetAndRecordsWhatWasAcknowledged "127.0.0.1:$port" > "$work/phase1.log" 2>&1 &
writer=$!
wait_file "$work/streaming" "$writer" || { cat "$work/phase1.log"; fail "the fleet did not start"; }
podman kill --signal KILL "$run_id-one" >/dev/null
wait "$writer" || { cat "$work/phase1.log"; fail "the fleet phase failed"; }
grep -h "acknowledged before the kill" "$work/phase1.log"
podman rm -f "$run_id-one" >/dev/null
port=$(free_port)
run_server "$run_id-two" "$port"
phase AFreshContainerOnTheVolumeHasEverythingAcknowledged "127.0.0.1:$port"

step "drain: podman stop while a stream is open"
rm -f "$work/streaming"
phase AStopDrainsTheOpenStreams "127.0.0.1:$port" > "$work/drain.log" 2>&1 &
streamer=$!
wait_file "$work/streaming" "$streamer" || { cat "$work/drain.log"; fail "the stream did not start"; }
stop_started=$SECONDS
podman stop -t 60 "$run_id-two" >/dev/null
wait "$streamer" || { cat "$work/drain.log"; fail "the drain phase failed"; }
code=$(podman inspect "$run_id-two" --format '{{.State.ExitCode}}')
[[ $code == 0 ]] || fail "the server exited with $code on SIGTERM (killed, not drained?)"
echo "drained and stopped in $((SECONDS - stop_started)) s (exit code 0)"

step "the compose stack: Redis, three replicas, nginx"
export OPPORTUNE_IMAGE=$image OPPORTUNE_PROXY_PORT
OPPORTUNE_PROXY_PORT=$(free_port)
"${compose[@]}" up -d > "$work/compose.log" 2>&1 || { tail -30 "$work/compose.log"; fail "podman-compose up failed"; }
replicas=("${project}_opportune-1_1" "${project}_opportune-2_1" "${project}_opportune-3_1")
for c in "${project}_redis_1" "${replicas[@]}"; do wait_healthy "$c"; done
proxy=127.0.0.1:$OPPORTUNE_PROXY_PORT
for ((i = 0; i < 120; ++i)); do "$cli" health --server "$proxy" >/dev/null 2>&1 && break; sleep 0.5; done
"$cli" health --server "$proxy" || fail "nginx does not reach the replicas"
echo "stack healthy $((SECONDS - started)) s into the test"
phase AFleetThroughTheProxyOutlivesAKilledReplica "$proxy" \
  OPPORTUNE_TEST_KILL="bash $root/tests/deploy/kill_serving_replica.sh ${replicas[*]}"

echo "container test passed in $((SECONDS - started)) s"
