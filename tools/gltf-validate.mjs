// gltf-validate.mjs — the Khronos glTF validator (npm `gltf-validator`) on each file named: prints its errors and warnings, exits 1 if any file has an error.
// Install: npm install -g gltf-validator. Run: node tools/gltf-validate.mjs FILE.gltf|FILE.glb ...
// tests/gltf.rs runs it on every file its tests write when GPURT_GLTF_VALIDATOR names this script.
import { createRequire } from "node:module";
import { execSync } from "node:child_process";
import { readFile } from "node:fs/promises";
import path from "node:path";

const require = createRequire(import.meta.url);
const root = execSync("npm root -g").toString().trim();
const validator = require(path.join(root, "gltf-validator"));

let failed = 0;
for (const file of process.argv.slice(2)) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, {
    uri: file,
    externalResourceFunction: (uri) => readFile(path.join(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const { numErrors, numWarnings, messages } = report.issues;
  console.log(`${file}: ${numErrors} errors, ${numWarnings} warnings`);
  for (const m of messages.filter((m) => m.severity <= 1)) {
    console.log(`  ${m.severity === 0 ? "error" : "warning"} ${m.code} at ${m.pointer ?? "-"}: ${m.message}`);
  }
  if (numErrors > 0) failed += 1;
}
process.exit(failed > 0 ? 1 : 0);
