#!/usr/bin/env node
// Generates the message and service types from the service's proto with ts-proto (a
// protoc plugin, from npm) and Debian's protoc, into src/generated/, and copies into
// the package what it ships besides the code: the proto (proto/) and the paper's
// running example (data/, for runningExample()). Run by `npm run build` (and so by
// `npm pack`) from the checkout: ../../proto and ../../examples.
import { execFileSync } from "node:child_process";
import { cpSync, mkdirSync, rmSync } from "node:fs";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";

const here = resolve(dirname(fileURLToPath(import.meta.url)), "..");
const protoDir = resolve(here, "../../proto");
const examplesDir = resolve(here, "../../examples");
const examples = ["cleaning-robot.grid", "cleaning-robot.json", "po1.pref", "po2.pref"];
const files = ["opportune/v1/opportune.proto", "google/rpc/status.proto"];
const out = join(here, "src/generated");
rmSync(out, { recursive: true, force: true });
mkdirSync(out, { recursive: true });
execFileSync("protoc", [
  `--plugin=protoc-gen-ts_proto=${join(here, "node_modules/.bin/protoc-gen-ts_proto")}`,
  `--ts_proto_out=${out}`,
  // grpc-js clients; absent message fields optional in literals (fromPartial);
  // 64-bit numbers as numbers (sequence numbers stay far below 2^53).
  "--ts_proto_opt=outputServices=grpc-js,esModuleInterop=true,env=node,forceLong=number",
  `--proto_path=${protoDir}`,
  ...files,
], { stdio: "inherit" });
rmSync(join(here, "proto"), { recursive: true, force: true });
for (const f of files) {
  mkdirSync(dirname(join(here, "proto", f)), { recursive: true });
  cpSync(join(protoDir, f), join(here, "proto", f));
}
rmSync(join(here, "data"), { recursive: true, force: true });
mkdirSync(join(here, "data"));
for (const f of examples) cpSync(join(examplesDir, f), join(here, "data", f));
console.log(`generated src/generated from ${protoDir}`);
