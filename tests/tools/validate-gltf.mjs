// Validates glTF 2.0 assets (.gltf and .glb) with the Khronos glTF-Validator and fails on any
// error. Usage: node validate-gltf.mjs [--no-warnings] FILE...
// External resources (images next to a .gltf) are read relative to the asset; data: URIs are
// the validator's own business. --no-warnings fails on warnings too. Prints every issue.
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const args = process.argv.slice(2);
const strict = args[0] === '--no-warnings';
const files = strict ? args.slice(1) : args;
if (files.length === 0) {
  console.error('usage: validate-gltf.mjs [--no-warnings] FILE...');
  process.exit(2);
}

let failed = 0;
for (const file of files) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)))),
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  for (const m of messages) {
    const severity = ['error', 'warning', 'info', 'hint'][m.severity] ?? m.severity;
    console.log(`${file}: ${severity} ${m.code} at ${m.pointer ?? m.offset ?? ''}: ${m.message}`);
  }
  const loaded = (report.info?.resources ?? []).map((r) => `${r.pointer} ${r.storage}`).join(', ');
  console.log(`${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos, ` +
              `${numHints} hints; resources: ${loaded || 'none'}`);
  if (numErrors > 0 || (strict && numWarnings > 0))
    failed++;
}
console.log(`${files.length - failed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
