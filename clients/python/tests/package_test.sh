#!/usr/bin/env bash
# The Python client as a user gets it, from a scratch directory outside the checkout:
#   package_test.sh SOURCE_DIR SERVER_BINARY
# builds the wheel (Debian's python3-build, offline), installs it into a fresh virtual
# environment over Debian's grpcio and protobuf, then runs there: the tests against the
# installed package and a real server; every python block of the README; both examples
# (the fleet through a server kill and restart); mypy --strict on the package and the
# examples.
set -euo pipefail
root=$(cd "$1" && pwd)
server_binary=$(realpath "$2")
python=/usr/bin/python3
work=$(mktemp -d /tmp/opportune-python.XXXXXX)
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

step "the wheel, built from a copy of what it needs (clients/python, proto, examples)"
mkdir -p "$work/src/clients"
cp -r "$root/clients/python" "$work/src/clients/python"
cp -r "$root/proto" "$root/examples" "$work/src/"
rm -rf "$work/src/clients/python/opportune_client/_generated" "$work/src/clients/python/build"
$python -m build --wheel --no-isolation --outdir "$work/dist" "$work/src/clients/python" \
  > "$work/build.log" 2>&1 || { tail -20 "$work/build.log"; fail "the wheel did not build"; }
wheel=$(ls "$work"/dist/opportune_client-*.whl)
echo "built $(basename "$wheel")"

step "a fresh virtual environment (over Debian's grpcio and protobuf), the wheel installed"
$python -m venv --system-site-packages "$work/venv"
"$work/venv/bin/pip" install --no-index --no-deps --quiet "$wheel"
venv_python=$work/venv/bin/python
mkdir "$work/run" && cd "$work/run"  # nothing of the checkout on the path from here on
cp -r "$root/clients/python/tests" "$work/run/tests"
cp -r "$root/clients/python/examples" "$work/run/examples"
$venv_python - <<'EOF'
import opportune_client, sys
assert "site-packages" in opportune_client.__file__, opportune_client.__file__
print("imported from", opportune_client.__file__)
EOF

step "the tests, against the installed package"
OPPORTUNE_SERVER_BINARY=$server_binary $venv_python -m pytest -q -p no:cacheprovider tests

step "a server for the README and the examples"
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
export OPPORTUNE_SERVER=127.0.0.1:$port

step "every python block of the README"
$venv_python - "$root/clients/python/README.md" "$work/snippets" <<'EOF'
import os, re, sys
text = open(sys.argv[1]).read()
blocks = re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)
assert blocks, "the README has no python blocks"
os.makedirs(sys.argv[2])
for i, block in enumerate(blocks):
    with open(os.path.join(sys.argv[2], f"snippet_{i}.py"), "w") as f:
        f.write(block)
print(len(blocks), "blocks")
EOF
for snippet in "$work"/snippets/*.py; do
  $venv_python "$snippet" > "$work/snippet.log" 2>&1 ||
    { cat "$work/snippet.log"; fail "README block $(basename "$snippet") failed"; }
done

step "examples/plan_running_example.py"
$venv_python examples/plan_running_example.py "$OPPORTUNE_SERVER" > "$work/plan.log" 2>&1 ||
  { cat "$work/plan.log"; fail "plan_running_example.py failed"; }
grep -q "step 2:" "$work/plan.log" || { cat "$work/plan.log"; fail "plan_running_example.py did not walk"; }

step "examples/fleet.py: 16 robots, the server killed and restarted mid-run"
$venv_python -u examples/fleet.py "$OPPORTUNE_SERVER" --robots 16 --steps 400 \
  > "$work/fleet.log" 2>&1 &
fleet=$!
for ((i = 0; i < 300; ++i)); do grep -q "^session" "$work/fleet.log" && break; sleep 0.1; done
sleep 0.5
{ kill -9 "$server_pid" && wait "$server_pid"; } 2>/dev/null || true
sleep 0.5
start_server "$port"
wait "$fleet" || { cat "$work/fleet.log"; fail "fleet.py failed"; }
grep -q "^fleet done: 16 robots" "$work/fleet.log" || { cat "$work/fleet.log"; fail "fleet.py did not finish"; }
session=$(sed -n 's/^session \(s-[^:]*\):.*/\1/p' "$work/fleet.log")
reconnects=$(sed -n 's/.* \([0-9]*\) reconnections/\1/p' "$work/fleet.log")
((reconnects >= 1)) || { cat "$work/fleet.log"; fail "the fleet did not see the restart"; }
echo "fleet finished through the restart ($reconnects reconnections)"
# Resumed by a second run: every robot goes on from where the server is.
$venv_python examples/fleet.py "$OPPORTUNE_SERVER" --session "$session" --steps 420 \
  > "$work/resume.log" 2>&1 || { cat "$work/resume.log"; fail "fleet.py --session failed"; }
grep -q "resuming 16 robots" "$work/resume.log" || { cat "$work/resume.log"; fail "no resume"; }

step "mypy --strict on the installed package and the examples"
cp "$root/clients/python/pyproject.toml" "$work/mypy.toml"
for target in "-p opportune_client" "examples"; do
  # shellcheck disable=SC2086
  $python -m mypy --strict --config-file "$work/mypy.toml" --python-executable "$venv_python" \
    $target || fail "mypy --strict $target"
done
echo "python package: every check passed"
