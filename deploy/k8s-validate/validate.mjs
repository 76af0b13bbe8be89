#!/usr/bin/env node
// Validates Kubernetes manifests offline, with no cluster:
//   node validate.mjs FILE_OR_DIR...
// 1. every document against its kind's JSON schema from the Kubernetes API's OpenAPI
//    definitions (kubernetes-models, generated from Kubernetes 1.27's spec: types,
//    required fields, enums, formats such as int32);
// 2. unknown fields (a misspelt `livenesProbe` is silently ignored by the schemas, as
//    by the API server without strict validation): each document is type-checked as
//    an object literal of the same models' TypeScript interface, whose excess-property
//    check refuses any field the API does not define.
// Prints one line per problem (FILE#DOC KIND/NAME: what) and exits 1 if there is any.
import { execFileSync } from "node:child_process";
import { mkdtempSync, readdirSync, readFileSync, rmSync, statSync, writeFileSync } from "node:fs";
import { dirname, join, relative } from "node:path";
import { fileURLToPath } from "node:url";
import { parseAllDocuments } from "yaml";

const here = dirname(fileURLToPath(import.meta.url));

function manifestFiles(paths) {
  const files = [];
  for (const p of paths) {
    if (statSync(p).isDirectory()) {
      for (const name of readdirSync(p).sort()) {
        if (/\.ya?ml$/.test(name)) files.push(join(p, name));
      }
    } else {
      files.push(p);
    }
  }
  return files;
}

// "apps/v1" + "Deployment" -> the model module and its interface.
function modelOf(apiVersion, kind) {
  if (typeof apiVersion !== "string" || typeof kind !== "string" || !/^\w+$/.test(kind)) {
    return null;
  }
  const parts = apiVersion.split("/");
  if (parts.length > 2 || !parts.every((p) => /^[\w.]+$/.test(p))) return null;
  return { module: `kubernetes-models/${parts.join("/")}/${kind}`, type: `I${kind}` };
}

const paths = process.argv.slice(2);
if (paths.length === 0) {
  console.error("usage: validate.mjs FILE_OR_DIR...");
  process.exit(2);
}
const problems = [];
const typed = [];  // {where, model, json} for the unknown-field check
let documents = 0;
for (const file of manifestFiles(paths)) {
  const docs = parseAllDocuments(readFileSync(file, "utf8"));
  for (const [i, doc] of docs.entries()) {
    const at = `${relative(process.cwd(), file)}#${i + 1}`;
    if (doc.errors.length > 0) {
      problems.push(`${at}: YAML: ${doc.errors[0].message}`);
      continue;
    }
    const object = doc.toJS();
    if (object === null || object === undefined) continue;  // an empty document
    ++documents;
    const where = `${at} ${object.kind}/${object.metadata?.name ?? "?"}`;
    const model = modelOf(object.apiVersion, object.kind);
    let Model;
    try {
      Model = model && (await import(model.module))[object.kind];
    } catch {
      Model = undefined;
    }
    if (!Model) {
      problems.push(`${where}: unknown apiVersion/kind ${object.apiVersion}/${object.kind}`);
      continue;
    }
    try {
      new Model(object).validate();
    } catch (e) {
      problems.push(`${where}: ${e.message}`);
    }
    typed.push({ where, model, json: JSON.stringify(object) });
  }
}

if (typed.length > 0) {
  const dir = mkdtempSync(join(here, ".check-"));
  try {
    const lines = typed.map(
      (t, i) => `import type { ${t.model.type} as T${i} } from "${t.model.module}";\n` +
                `export const d${i}: T${i} = ${t.json};`);
    writeFileSync(join(dir, "manifests.ts"), lines.join("\n") + "\n");
    try {
      execFileSync(process.execPath,
                   [join(here, "node_modules/typescript/bin/tsc"), "--noEmit", "--strict",
                    "--module", "nodenext", "--moduleResolution", "nodenext",
                    "--skipLibCheck", "--pretty", "false", join(dir, "manifests.ts")],
                   { cwd: here, encoding: "utf8", stdio: ["ignore", "pipe", "pipe"] });
    } catch (e) {
      for (const line of String(e.stdout).split("\n")) {
        // manifests.ts(LINE,COL): error TSxxxx: message; line 2i + 2 is document i.
        const m = /manifests\.ts\((\d+),\d+\): error TS\d+: (.*)/.exec(line);
        if (m) {
          const t = typed[Math.floor((Number(m[1]) - 1) / 2)];
          problems.push(`${t ? t.where : "?"}: ${m[2]}`);
        }
      }
      if (!problems.length) problems.push(`type check failed: ${e.stdout}${e.stderr}`);
    }
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

for (const p of problems) console.log(p);
if (problems.length > 0) process.exit(1);
console.log(`${documents} manifests valid (Kubernetes 1.27 schemas, no unknown fields)`);
