#!/usr/bin/env bash
# deploy/k8s against the Kubernetes API's schemas, offline (deploy/k8s-validate): the
# shipped manifests pass; copies broken in four ways each fail, with the reason.
set -euo pipefail
root=$1
validate=(node "$root/deploy/k8s-validate/validate.mjs")
[[ -d $root/deploy/k8s-validate/node_modules ]] ||
  { echo "deploy/k8s-validate/node_modules is missing: run scripts/install-deps.sh" >&2; exit 1; }
"${validate[@]}" "$root/deploy/k8s"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
deployment=$root/deploy/k8s/deployment.yaml
expect_rejected() {  # NAME SED_EXPRESSION EXPECTED_MESSAGE
  sed "$2" "$deployment" > "$work/$1.yaml"
  if cmp -s "$deployment" "$work/$1.yaml"; then
    echo "FAIL: the $1 edit changed nothing (deployment.yaml changed?)" >&2; exit 1
  fi
  local out
  if out=$("${validate[@]}" "$work/$1.yaml"); then
    echo "FAIL: a manifest with $1 was accepted" >&2; exit 1
  fi
  if ! grep -qF -- "$3" <<<"$out"; then
    echo "FAIL: $1 rejected without naming it: $out" >&2; exit 1
  fi
  echo "rejected ($1): $out"
}
expect_rejected misspelt-field 's/livenessProbe:/livenesProbe:/' "'\"livenesProbe\"' does not exist"
expect_rejected wrong-type 's/replicas: 3/replicas: three/' "spec/replicas must be integer"
expect_rejected missing-required 's/- name: opportune-server/- tty: true/' "must have required property name"
expect_rejected out-of-range 's/containerPort: 50051/containerPort: 5000000000/' 'must match format "int32"'
printf 'apiVersion: apps/v1\nkind: Deploymnet\nmetadata: {name: x}\n' > "$work/kind.yaml"
if out=$("${validate[@]}" "$work/kind.yaml") || ! grep -q "unknown apiVersion/kind" <<<"$out"; then
  echo "FAIL: an unknown kind was accepted: $out" >&2; exit 1
fi
echo "rejected (unknown kind): $out"
echo "k8s manifests: valid, and every broken copy rejected"
