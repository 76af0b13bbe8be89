#!/usr/bin/env bash
# The TypeScript client as a user gets it, from a scratch directory outside the
# checkout:
#   package_test.sh SOURCE_DIR SERVER_BINARY
# in a copy of the package: npm ci, the tests against a real server, npm pack; then in
# a fresh Node project that installs the tarball (no environment variable of ours
# set): the README's ts blocks and examples/fleet.ts compiled with tsc --strict and run
# against a real server, the fleet through a server kill and restart, then resumed.
set -euo pipefail
root=$(cd "$1" && pwd)
server_binary=$(realpath "$2")
work=$(mktemp -d /tmp/opportune-typescript.XXXXXX)
server_pid=""
cleanup() {
  if [[ -n $server_pid ]]; then
    { kill -9 "$server_pid" && wait "$server_pid"; } 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "package_test: FAIL: $*" >&2; exit 1; }
step() { echo "== $*"; }
unset OPPORTUNE_PROTO_DIR OPPORTUNE_EXAMPLES_DIR OPPORTUNE_SERVER

step "a copy of the package (with the proto and examples it is built from): npm ci, tests"
mkdir -p "$work/src/clients"
(cd "$root/clients/typescript" &&
  tar --exclude=node_modules --exclude=dist --exclude=build-test --exclude=src/generated \
      --exclude=proto --exclude=data --exclude='*.tgz' -c .) |
  (mkdir "$work/src/clients/typescript" && tar -x -C "$work/src/clients/typescript")
cp -r "$root/proto" "$root/examples" "$work/src/"
package=$work/src/clients/typescript
(cd "$package" && npm ci --prefer-offline --no-audit --no-fund --loglevel=error)
(cd "$package" && OPPORTUNE_SERVER_BINARY=$server_binary npm test --silent) > "$work/test.log" 2>&1 ||
  { cat "$work/test.log"; fail "npm test"; }
grep -E "^# (pass|fail)" "$work/test.log"

step "npm pack (of the build the tests just ran: prepack would build it again)"
(cd "$package" && npm pack --ignore-scripts --silent --pack-destination "$work") > "$work/pack.log" 2>&1 ||
  { cat "$work/pack.log"; fail "npm pack"; }
tarball=$(ls "$work"/opportune-client-*.tgz)
tar -tzf "$tarball" > "$work/contents"
for f in package/dist/index.js package/dist/index.d.ts package/dist/generated/opportune/v1/opportune.d.ts \
         package/proto/opportune/v1/opportune.proto package/data/po2.pref; do
  grep -qx "$f" "$work/contents" || fail "the tarball lacks $f"
done
if grep -q "^package/src/\|^package/test/" "$work/contents"; then fail "the tarball ships sources or tests"; fi
echo "$(basename "$tarball"): $(wc -l < "$work/contents") files"

step "a fresh project that installs the tarball"
app=$work/app
mkdir "$app" && cd "$app"
npm init -y > /dev/null
npm install --prefer-offline --no-audit --no-fund --loglevel=error "$tarball" typescript@5.9.3 @types/node@20
cat > tsconfig.json <<'JSON'
{ "compilerOptions": { "target": "ES2022", "module": "commonjs", "strict": true,
                       "esModuleInterop": true, "outDir": "out" },
  "include": ["*.ts"] }
JSON
node - "$root/clients/typescript/README.md" <<'JS'
const fs = require("fs");
const blocks = [...fs.readFileSync(process.argv[2], "utf8").matchAll(/^```ts\n([\s\S]*?)^```/gm)].map((m) => m[1]);
if (blocks.length === 0) throw new Error("the README has no ts blocks");
blocks.forEach((b, i) => fs.writeFileSync(`snippet_${i}.ts`, b));
console.log(`${blocks.length} blocks`);
JS
cp "$root/clients/typescript/examples/fleet.ts" .
npx --no-install tsc -p . || fail "tsc --strict on the README's blocks and the example"

step "a server; the README's blocks against it"
start_server() {  # PORT (0: any)
  rm -f "$work/ports"
  "$server_binary" --listen="127.0.0.1:$1" --port-file="$work/ports" --metrics-listen=off \
    --drain-linger-seconds=0 --store="sqlite:$work/store.db" 2>>"$work/server.log" &
  server_pid=$!
  for ((i = 0; i < 300; ++i)); do [[ -s $work/ports ]] && break; sleep 0.1; done
  [[ -s $work/ports ]] || fail "the server did not start"
  port=$(awk '$1 == "grpc" {print $2}' "$work/ports")
}
start_server 0
for snippet in out/snippet_*.js; do
  OPPORTUNE_SERVER=127.0.0.1:$port node "$snippet" > "$work/snippet.log" 2>&1 ||
    { cat "$work/snippet.log"; fail "README block $snippet failed"; }
done

step "examples/fleet.ts: 12 robots, the server killed and restarted mid-run"
node out/fleet.js "127.0.0.1:$port" 12 300 > "$work/fleet.log" 2>&1 &
fleet=$!
for ((i = 0; i < 300; ++i)); do grep -q "^session" "$work/fleet.log" && break; sleep 0.1; done
sleep 0.5
{ kill -9 "$server_pid" && wait "$server_pid"; } 2>/dev/null || true
sleep 0.5
start_server "$port"
wait "$fleet" || { cat "$work/fleet.log"; fail "fleet.js failed"; }
grep -q "^fleet done: 12 robots" "$work/fleet.log" || { cat "$work/fleet.log"; fail "the fleet did not finish"; }
reconnects=$(sed -n 's/.* \([0-9]*\) reconnections/\1/p' "$work/fleet.log")
((reconnects >= 1)) || { cat "$work/fleet.log"; fail "the fleet did not see the restart"; }
session=$(sed -n 's/^session \(s-[^:]*\):.*/\1/p' "$work/fleet.log")
node out/fleet.js "127.0.0.1:$port" 12 320 "$session" > "$work/resume.log" 2>&1 ||
  { cat "$work/resume.log"; fail "fleet.js resume failed"; }
grep -q "resuming 12 robots" "$work/resume.log" || { cat "$work/resume.log"; fail "no resume"; }
echo "fleet finished through the restart ($reconnects reconnections), then resumed"
echo "typescript package: every check passed"
