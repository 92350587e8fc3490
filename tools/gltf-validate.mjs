// Validates one .glb/.gltf with the Khronos glTF-Validator (npm `gltf-validator`, a library
// with no CLI of its own). Prints {numErrors, numWarnings, messages} as JSON on stdout and
// exits 1 when there are errors, 2 when the file cannot be read or the validator is missing.
//
//   node tools/gltf-validate.mjs out.glb      (install with: npm install --prefix tools)
import { readFile } from "node:fs/promises";
import path from "node:path";

const file = process.argv[2];
if (!file) {
  console.error("usage: node tools/gltf-validate.mjs FILE.glb");
  process.exit(2);
}

let validator;
try {
  validator = await import("gltf-validator");
} catch (e) {
  console.error(`gltf-validator is not installed (${e.code ?? e.message}); run scripts/test.sh or: npm install --prefix tools`);
  process.exit(2);
}

let bytes;
try {
  bytes = new Uint8Array(await readFile(file));
} catch (e) {
  console.error(`${file}: ${e.message}`);
  process.exit(2);
}

let report;
try {
  report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 200,
    // A GLB from graspxr is self-contained; any external reference is itself a problem.
    externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri} not allowed`)),
  });
} catch (e) {
  // Not glTF at all: the validator throws instead of reporting.
  const message = { code: "NOT_GLTF", message: String(e.message ?? e), severity: 0, pointer: "" };
  console.log(JSON.stringify({ numErrors: 1, numWarnings: 0, messages: [message] }, null, 2));
  process.exit(1);
}
const { numErrors, numWarnings, messages } = report.issues;
console.log(JSON.stringify({ numErrors, numWarnings, messages }, null, 2));
process.exit(numErrors > 0 ? 1 : 0);
