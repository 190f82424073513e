#!/usr/bin/env node
// Validates JSON documents against a JSON Schema 2020-12 with ajv (strict mode, all errors).
//
//   node tests/tools/validate-schema.mjs SCHEMA [FILE...]
//
// FILE "-" or no FILE reads one document from stdin. Prints one line per fault,
// "FILE: POINTER: MESSAGE", and exits 0 when every document is valid, 1 when one is not,
// 2 when the schema or a file cannot be read or parsed (a broken check, not a broken document).
// The schema itself must compile under ajv's strict mode, so that a typo in a keyword fails
// loudly instead of checking nothing.
import { readFileSync } from "node:fs";
import Ajv2020 from "ajv/dist/2020.js";
import addFormats from "ajv-formats";

function usage(message) {
  process.stderr.write(`validate-schema: ${message}\n`);
  process.stderr.write("usage: node validate-schema.mjs SCHEMA [FILE|-]...\n");
  process.exit(2);
}

function readJson(path) {
  let text;
  try {
    text = readFileSync(path === "-" ? 0 : path, "utf8");
  } catch (e) {
    usage(`cannot read ${path}: ${e.message}`);
  }
  try {
    return JSON.parse(text);
  } catch (e) {
    usage(`${path} is not JSON: ${e.message}`);
  }
}

const [schemaPath, ...files] = process.argv.slice(2);
if (schemaPath === undefined || schemaPath.startsWith("--")) usage("no schema given");
if (files.length === 0) files.push("-");

const ajv = new Ajv2020({ strict: true, allErrors: true });
addFormats(ajv);
let validate;
try {
  validate = ajv.compile(readJson(schemaPath));
} catch (e) {
  usage(`the schema ${schemaPath} does not compile: ${e.message}`);
}

let invalid = 0;
for (const file of files) {
  const name = file === "-" ? "<stdin>" : file;
  if (validate(readJson(file))) continue;
  invalid++;
  for (const err of validate.errors) {
    const extra = err.params && err.params.additionalProperty
      ? ` (${err.params.additionalProperty})`
      : err.params && err.params.allowedValues
        ? ` (${err.params.allowedValues.join(", ")})`
        : "";
    process.stdout.write(`${name}: ${err.instancePath || "/"}: ${err.message}${extra}\n`);
  }
}
process.exit(invalid ? 1 : 0);
