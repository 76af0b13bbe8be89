#!/usr/bin/env bash
# Everything a container engine needs on a host like ours, in one place, so that no test
# and no operator has to rediscover it. Source it:
#
#   source scripts/container-env.sh
#   container_setup            # installs podman & co. (apt), writes the engine config
#   container_base_images      # debian:12 and debian:12-slim, made locally if missing
#   podman build "${CONTAINER_BUILD_FLAGS[@]}" -t opportune:latest .
#   podman run "${CONTAINER_RUN_FLAGS[@]}" ... opportune:latest
#
# Or run it: `scripts/container-env.sh setup|base-images|check|env`.
#
# Which settings are only for restricted hosts (a VM without a container registry, a
# hybrid cgroup layout, low ulimits): see deploy/README.md, "Restricted hosts". On a
# host where podman works out of the box, CONTAINER_RESTRICTED=0 leaves the engine's
# defaults alone (the base images are then still made locally unless they exist).

# The engine settings go into a containers.conf of our own (CONTAINERS_CONF), so plain
# `podman` and `podman-compose` both pick them up:
# - runtime runc: crun refuses this host's hybrid cgroup layout;
# - cgroupfs: no systemd user session to ask for cgroups;
# - ulimits no higher than the host's (podman's defaults are refused);
CONTAINER_STATE_DIR=${CONTAINER_STATE_DIR:-/var/tmp/opportune-containers}
CONTAINER_RESTRICTED=${CONTAINER_RESTRICTED:-1}

# `podman build` flags: chroot isolation (no nested namespaces needed), the host's
# network (apt in the build reaches the Debian mirror), and the docker format, which
# keeps HEALTHCHECK (OCI images drop it).
CONTAINER_BUILD_FLAGS=(--format docker)
if [[ $CONTAINER_RESTRICTED == 1 ]]; then
  CONTAINER_BUILD_FLAGS+=(--isolation chroot --network host)
fi

container_limit() {  # the host's hard limit for `ulimit -H$1`, capped at $2
  local hard
  hard=$(ulimit -H"$1")
  if [[ $hard == unlimited || $hard -gt $2 ]]; then echo "$2"; else echo "$hard"; fi
}
CONTAINER_NOFILE=$(container_limit n 4096)
CONTAINER_NPROC=$(container_limit u 4096)
CONTAINER_RUN_FLAGS=(--ulimit "nofile=$CONTAINER_NOFILE:$CONTAINER_NOFILE"
                     --ulimit "nproc=$CONTAINER_NPROC:$CONTAINER_NPROC")

container_write_config() {
  mkdir -p "$CONTAINER_STATE_DIR"
  if [[ $CONTAINER_RESTRICTED == 1 ]]; then
    cat > "$CONTAINER_STATE_DIR/containers.conf" <<EOF
[containers]
default_ulimits = ["nofile=$CONTAINER_NOFILE:$CONTAINER_NOFILE", "nproc=$CONTAINER_NPROC:$CONTAINER_NPROC"]

[engine]
runtime = "runc"
cgroup_manager = "cgroupfs"
events_logger = "file"
EOF
    export CONTAINERS_CONF="$CONTAINER_STATE_DIR/containers.conf"
  fi
}

# Installs what containers need from the Debian registry (only what is missing).
container_setup() {
  local need=()
  command -v podman >/dev/null || need+=(podman)
  command -v runc >/dev/null || need+=(runc)
  command -v debootstrap >/dev/null || need+=(debootstrap)
  command -v podman-compose >/dev/null || need+=(podman-compose)
  if ((${#need[@]})); then
    local sudo=""
    [[ $(id -u) == 0 ]] || sudo=sudo
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      "${need[@]}" uidmap slirp4netns fuse-overlayfs >/dev/null
  fi
  container_write_config
}

# The Debian mirror this host uses (the base images use it too).
container_mirror() {
  local uri
  uri=$(grep -rhoE '^(URIs: |deb )\S+debian/?\b' /etc/apt/sources.list.d /etc/apt/sources.list \
          2>/dev/null | grep -v security | head -1 | awk '{print $2}')
  echo "${uri:-http://deb.debian.org/debian}"
}

# Whether podman can create and run a container here: prints the reason if not.
container_check() {
  container_write_config
  if ! command -v podman >/dev/null; then
    echo "podman is not installed (scripts/container-env.sh setup)"
    return 1
  fi
  local out
  if ! out=$(podman run --rm "${CONTAINER_RUN_FLAGS[@]}" --network none debian:12-slim true 2>&1); then
    echo "podman cannot run a container here: $out"
    return 1
  fi
}

# debian:12 (debootstrap minbase) and debian:12-slim (the same, without documentation,
# man pages, locales, apt lists and caches, and with dpkg told to leave them out of
# every package installed later: the way Debian's own slim images are made). Kept
# between runs; made when missing.
container_base_images() {
  container_write_config
  if ! podman image exists debian:12 || ! podman image exists debian:12-slim; then
    local root="$CONTAINER_STATE_DIR/rootfs"
    rm -rf "$root"
    debootstrap --variant=minbase bookworm "$root" "$(container_mirror)" >/dev/null
    # The host's sources (updates and security too), so images get the host's versions.
    if compgen -G "/etc/apt/sources.list.d/*.sources" >/dev/null; then
      cp /etc/apt/sources.list.d/*.sources "$root/etc/apt/sources.list.d/"
      rm -f "$root/etc/apt/sources.list"
    fi
    rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*
    tar -C "$root" -c . | podman import - debian:12 >/dev/null
    container_slim "$root"
    tar -C "$root" -c . | podman import - debian:12-slim >/dev/null
    rm -rf "$root"
  fi
}

# Debian's slim variant (debuerreotype's --slimify): dpkg excludes, then the files.
container_slim() {
  local root=$1
  mkdir -p "$root/etc/dpkg/dpkg.cfg.d"
  cat > "$root/etc/dpkg/dpkg.cfg.d/docker" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/lintian/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
EOF
  cat > "$root/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
EOF
  echo 'Acquire::Languages "none";' > "$root/etc/apt/apt.conf.d/docker-no-languages"
  find "$root/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
  find "$root/usr/share/doc" -mindepth 1 -type d -empty -delete
  rm -rf "$root"/usr/share/{man,groff,info,lintian,linda}/*
  find "$root/usr/share/locale" -mindepth 1 -maxdepth 1 -not -name locale.alias \
    -exec rm -rf {} +
  rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/* "$root"/var/cache/debconf/*-old \
    "$root"/var/log/* "$root"/tmp/*
}

if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
  set -euo pipefail
  case ${1:-env} in
    setup) container_setup ;;
    base-images) container_setup && container_base_images ;;
    check) container_check ;;
    env)
      container_write_config
      echo "export CONTAINERS_CONF=${CONTAINERS_CONF:-}"
      echo "# podman build ${CONTAINER_BUILD_FLAGS[*]} ..."
      echo "# podman run ${CONTAINER_RUN_FLAGS[*]} ..." ;;
    *) echo "usage: $0 setup|base-images|check|env" >&2; exit 2 ;;
  esac
fi
