#!/usr/bin/env bash
# The Dockerfile's runtime stage installs every Debian package whose shared libraries
# the shipped binaries load: for each library `ldd` resolves, the package `dpkg -S`
# names must be listed there, be a dependency of one listed (apt installs those), or
# come with debian:12-slim. A library added to the build without its runtime package
# would otherwise be found only when the container fails to start.
# Usage: runtime_packages_test.sh DOCKERFILE BINARY...
set -euo pipefail
dockerfile=$1
shift

# The packages of the runtime stage's `apt-get install` (the last FROM onwards).
listed=$(awk '/^FROM /{stage=""} {stage = stage "\n" $0} END{print stage}' "$dockerfile" |
  tr '\\' ' ' | tr '\n' ' ' | sed -n 's/.*--no-install-recommends \([^&]*\)&&.*/\1/p')
[[ -n "$listed" ]] || { echo "no apt-get install line in $dockerfile's last stage"; exit 1; }

# Every installed package's Depends and Pre-Depends, read once.
declare -A depends=()
while read -r name deps; do
  depends[$name]=$deps
done < <(dpkg-query -W -f '${Package} ${Depends}, ${Pre-Depends}\n' |
  sed 's/([^)]*)//g; s/|[^,]*//g; s/:any//g; s/,/ /g')

# Installed packages reachable from `$@` through those.
closure() {
  local -A seen=()
  local pending=("$@") p d
  while ((${#pending[@]})); do
    p=${pending[-1]}
    unset 'pending[-1]'
    [[ -n "${seen[$p]:-}" ]] && continue
    seen[$p]=1
    for d in ${depends[$p]:-}; do pending+=("$d"); done
  done
  printf '%s\n' "${!seen[@]}"
}

for p in $listed; do
  [[ -n "${depends[$p]+set}" ]] &&
    dpkg-query -W -f '${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' ||
    { echo "FAIL: $dockerfile lists $p, which is not an installed package here"; exit 1; }
done
allowed=$( (closure $listed; closure libc6 libgcc-s1 libstdc++6 zlib1g) | sort -u)

# Each loaded library's owner, asked of dpkg in one call: under the path ldd shows,
# its target, or either with /usr in front (Debian 12 merged /lib into /usr/lib).
libs=$(for binary in "$@"; do
  ldd "$binary" | awk '$2 == "=>" && $3 ~ /^\// {print $3}'
done | sort -u)
declare -A owner=()
while IFS= read -r line; do
  owner[${line#*: }]=${line%%:*}
done < <(for lib in $libs; do
  real=$(readlink -f "$lib")
  printf '%s\n' "$lib" "$real" "/usr$lib" "/usr$real"
done | sort -u | xargs dpkg -S 2>/dev/null || true)

status=0
for lib in $libs; do
  real=$(readlink -f "$lib")
  pkg=""
  for path in "$lib" "$real" "/usr$lib" "/usr$real"; do
    [[ -z "$pkg" && -n "${owner[$path]:-}" ]] && pkg=${owner[$path]}
  done
  if [[ -z "$pkg" ]]; then
    echo "FAIL: $lib is loaded, and no Debian package owns it"
    status=1
  elif ! grep -qx "$pkg" <<<"$allowed"; then
    echo "FAIL: $lib is loaded, from $pkg, which $dockerfile does not install"
    status=1
  fi
done
((status == 0)) && echo "every library of $# binaries comes from a package the image installs"
exit $status
