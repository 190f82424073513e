#!/usr/bin/env node
// Checks recorded HTTP exchanges against the contract, openapi/openapi.yaml.
//
//   node tests/tools/check-contract.mjs --openapi openapi.yaml --work DIR LOGDIR
//
// LOGDIR holds the *.jsonl files the HTTP test harness writes when IDMAT_CONTRACT_LOG is set
// (tests/http/harness.c): one exchange per line, {program, method, path, status, headers,
// body_base64 | body_len, ...}. The contract is bundled with redocly (its $refs into
// material-index.schema.json pulled in) into DIR/openapi.json, and each exchange is matched to
// its operation (path template and method; HEAD falls back to GET) and checked:
//   - the status is listed on the operation (or a range 4XX, or default);
//   - every header the response declares `required: true` is present, and every declared
//     header present is valid against its schema;
//   - the body is of a media type the response declares and, when JSON, valid against its
//     schema (ajv, JSON Schema 2020-12, all errors);
//   - a method the path does not have is answered 405 with Allow (or 404 when the path matched
//     no route at all), an unknown path 404, with a Problem body.
// Prints one line per mismatch, "program: METHOD path -> status: what", grouped, and exits 1
// when there is any; 2 when the check itself cannot run (no exchange recorded, a broken
// contract, unreadable log) -- an empty recording is a failure, never a pass.
import { execFileSync } from "node:child_process";
import { mkdirSync, readdirSync, readFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import Ajv2020 from "ajv/dist/2020.js";
import addFormats from "ajv-formats";

const METHODS = ["get", "head", "post", "put", "patch", "delete", "options"];

function die(message) {
  process.stderr.write(`check-contract: ${message}\n`);
  process.exit(2);
}

function parseArgs(argv) {
  const args = { openapi: null, work: null, logs: [] };
  for (let i = 0; i < argv.length; i++) {
    if (argv[i] === "--openapi") args.openapi = argv[++i];
    else if (argv[i] === "--work") args.work = argv[++i];
    else args.logs.push(argv[i]);
  }
  if (!args.openapi || !args.work || args.logs.length !== 1)
    die("usage: check-contract.mjs --openapi openapi.yaml --work DIR LOGDIR");
  return args;
}

// Bundles the contract into one JSON document with redocly (the pinned one of tests/tools).
function bundle(openapi, work) {
  mkdirSync(work, { recursive: true });
  const out = join(work, "openapi.json");
  const here = dirname(fileURLToPath(import.meta.url));
  const redocly = join(here, "node_modules", ".bin", "redocly");
  try {
    execFileSync(redocly, ["bundle", openapi, "--output", out, "--ext", "json"], {
      stdio: ["ignore", "ignore", "pipe"],
      env: { ...process.env, REDOCLY_TELEMETRY: "off", REDOCLY_SUPPRESS_UPDATE_NOTICE: "true" },
    });
  } catch (e) {
    die(`redocly bundle failed: ${e.stderr || e.message}`);
  }
  return JSON.parse(readFileSync(out, "utf8"));
}

function readLog(dir) {
  let files;
  try {
    files = readdirSync(dir).filter((f) => f.endsWith(".jsonl")).sort();
  } catch (e) {
    die(`cannot read the log directory ${dir}: ${e.message}`);
  }
  const exchanges = [];
  for (const f of files) {
    const lines = readFileSync(join(dir, f), "utf8").split("\n");
    lines.forEach((line, i) => {
      if (line === "") return;
      try {
        exchanges.push(JSON.parse(line));
      } catch (e) {
        die(`${f}:${i + 1} is not JSON: ${e.message}`);
      }
    });
  }
  if (exchanges.length === 0)
    die(`no exchange recorded in ${dir}: did the HTTP tests run with IDMAT_CONTRACT_LOG set?`);
  return exchanges;
}

// "Name: value" lines of the raw header block into a map of lower-case names to values.
function parseHeaders(raw) {
  const headers = new Map();
  for (const line of raw.split("\r\n").slice(1)) {
    const colon = line.indexOf(":");
    if (colon <= 0) continue;
    const name = line.slice(0, colon).trim().toLowerCase();
    const value = line.slice(colon + 1).trim();
    headers.set(name, headers.has(name) ? `${headers.get(name)}, ${value}` : value);
  }
  return headers;
}

// Path templates compiled to regular expressions, the most literal first.
function compilePaths(doc) {
  const templates = Object.keys(doc.paths).map((template) => {
    const params = (template.match(/\{[^}]+\}/g) || []).length;
    const source = template
      .split(/(\{[^}]+\})/)
      .map((part) => (part.startsWith("{") ? "([^/]+)" : part.replace(/[.*+?^$()|[\]\\]/g, "\\$&")))
      .join("");
    return { template, params, re: new RegExp(`^${source}$`) };
  });
  return templates.sort((a, b) => a.params - b.params);
}

// Follows $refs from the node at ptr; returns [node, the pointer of the node reached].
function resolve(doc, ptr) {
  for (let hops = 0; hops < 32; hops++) {
    const node = ptr
      .slice(2)
      .split("/")
      .reduce((n, p) => {
        const key = decodeURIComponent(p).replace(/~1/g, "/").replace(/~0/g, "~");
        return n === undefined || p === "" ? n : n[key];
      }, doc);
    if (!node || typeof node.$ref !== "string" || !node.$ref.startsWith("#/")) return [node, ptr];
    ptr = node.$ref;
  }
  die(`a $ref loop at ${ptr}`);
}

// A URI fragment of JSON pointer segments (escaped as RFC 6901, then percent-encoded).
const segment = (p) => encodeURIComponent(String(p).replace(/~/g, "~0").replace(/\//g, "~1"));
const pointer = (parts) => "#/" + parts.map(segment).join("/");
const sub = (ptr, ...parts) => `${ptr}/${parts.map(segment).join("/")}`;

function main() {
  const args = parseArgs(process.argv.slice(2));
  const doc = bundle(args.openapi, args.work);
  const exchanges = readLog(args.logs[0]);
  const paths = compilePaths(doc);

  const ajv = new Ajv2020({ strict: false, allErrors: true, validateSchema: false });
  addFormats(ajv);
  ajv.addSchema(doc, "urn:idmatd:openapi");
  const validators = new Map();
  const validatorAt = (ptr) => {
    if (!validators.has(ptr)) {
      try {
        validators.set(ptr, ajv.compile({ $ref: `urn:idmatd:openapi${ptr}` }));
      } catch (e) {
        die(`the schema at ${ptr} does not compile: ${e.message}`);
      }
    }
    return validators.get(ptr);
  };

  const mismatches = new Map(); // "what" -> [exchanges]
  const seen = new Set(); // "METHOD template status"
  const note = (x, what) => {
    const key = `${x.method} ${x.template || x.path.split("?")[0]} -> ${x.status}: ${what}`;
    if (!mismatches.has(key)) mismatches.set(key, []);
    mismatches.get(key).push(x);
  };

  for (const x of exchanges) {
    const rawPath = x.path.split("?")[0];
    const headers = parseHeaders(x.headers || "");
    const body = x.body_base64 !== undefined ? Buffer.from(x.body_base64, "base64") : null;
    const match = paths.find((p) => p.re.test(rawPath));
    x.template = match ? match.template : null;

    if (!headers.has("x-request-id")) note(x, "no X-Request-Id header");
    const method = x.method.toLowerCase();
    let responsePtr = null;
    if (!match || !METHODS.includes(method)) {
      // No route at all: a 404 R-API-ROUTE (or a 400 for a path that cannot be one).
      if (x.status === 404) responsePtr = "#/components/responses/NotFound";
      else if (x.status === 400) responsePtr = "#/components/responses/BadRequest";
      else if (x.status === 405) responsePtr = "#/components/responses/MethodNotAllowed";
      else note(x, "a path of no operation answered other than 400, 404 or 405");
    } else {
      const item = doc.paths[match.template];
      const opMethod = item[method] ? method : method === "head" && item.get ? "get" : null;
      if (opMethod === null) {
        if (x.status !== 405) note(x, `${x.method} is not an operation of this path, answered other than 405`);
        if (!headers.has("allow")) note(x, "405 without Allow");
        responsePtr = "#/components/responses/MethodNotAllowed";
      } else {
        const responses = item[opMethod].responses || {};
        const code = String(x.status);
        const key = code in responses ? code : `${code[0]}XX` in responses ? `${code[0]}XX` : "default" in responses ? "default" : null;
        if (key === null) {
          note(x, `status ${x.status} is not listed (listed: ${Object.keys(responses).join(", ")})`);
        } else {
          responsePtr = pointer(["paths", match.template, opMethod, "responses", key]);
        }
      }
    }
    seen.add(`${x.method} ${x.template}`);
    if (responsePtr === null) continue;
    const [response, at] = resolve(doc, responsePtr);
    if (response === undefined) die(`${responsePtr} does not resolve`);
    responsePtr = at;
    checkHeaders(doc, x, response, headers, note, validatorAt, responsePtr);
    if (x.method !== "HEAD") checkBody(x, response, headers, body, note, validatorAt, responsePtr);
  }

  // For the reader, not a failure: the operations no test reached.
  const unseen = [];
  for (const [template, item] of Object.entries(doc.paths))
    for (const m of METHODS) if (item[m] && !seen.has(`${m.toUpperCase()} ${template}`)) unseen.push(`${m.toUpperCase()} ${template}`);
  if (unseen.length > 0) process.stdout.write(`not exercised by any test: ${unseen.join("; ")}\n`);

  if (mismatches.size === 0) {
    process.stdout.write(`check-contract: ${exchanges.length} exchanges, ${seen.size} operations, all as the contract says\n`);
    process.exit(0);
  }
  let n = 0;
  for (const [what, xs] of [...mismatches].sort()) {
    n += xs.length;
    const x = xs[0];
    process.stdout.write(`${what}\n    (${xs.length}x; first: ${x.program}: ${x.method} ${x.path})\n`);
  }
  process.stdout.write(`check-contract: ${mismatches.size} kinds of mismatch in ${n} of ${exchanges.length} exchanges\n`);
  process.exit(1);
}

// Headers the contract documents where they are sent: one sent on a response that does not
// declare it is a mismatch too (Content-* and the transport's own are not checked).
const DOCUMENTED = ["etag", "location", "retry-after", "allow", "www-authenticate", "cache-control",
  "accept-ranges", "content-range", "vary", "x-image-width", "x-image-height"];

function checkHeaders(doc, x, response, headers, note, validatorAt, responsePtr) {
  const declared = new Set(Object.keys(response.headers || {}).map((h) => h.toLowerCase()));
  for (const name of DOCUMENTED) {
    if (!headers.has(name) || declared.has(name)) continue;
    // With --cors-origin every answer varies by Origin (documented with the CORS headers).
    if (name === "vary" && headers.get(name) === "Origin") continue;
    note(x, `header ${name} is sent but not documented`);
  }
  for (const name of Object.keys(response.headers || {})) {
    const [h, at] = resolve(doc, sub(responsePtr, "headers", name));
    const value = headers.get(name.toLowerCase());
    if (value === undefined) {
      if (h.required) note(x, `required header ${name} is missing`);
      continue;
    }
    if (!h.schema) continue;
    const validate = validatorAt(sub(at, "schema"));
    const typed = /^-?[0-9]+$/.test(value) && h.schema.type !== "string" ? Number(value) : value;
    if (!validate(typed)) note(x, `header ${name}: ${JSON.stringify(value)} ${validate.errors[0].message}`);
  }
}

function checkBody(x, response, headers, body, note, validatorAt, responsePtr) {
  const declared = response.content || {};
  const contentType = (headers.get("content-type") || "").split(";")[0].trim().toLowerCase();
  if (x.body_len === 0 && contentType === "") {
    if (Object.keys(declared).length > 0 && x.status !== 304) note(x, "no body, but the response declares content");
    return;
  }
  if (Object.keys(declared).length === 0) {
    if (x.body_len > 0) note(x, `a body (${contentType || "no Content-Type"}), but the response declares none`);
    return;
  }
  if (!(contentType in declared)) {
    note(x, `Content-Type ${contentType || "(none)"} is not declared (declared: ${Object.keys(declared).join(", ")})`);
    return;
  }
  const isJson = contentType === "application/json" || contentType.endsWith("+json");
  if (!isJson || body === null || !declared[contentType].schema) return;
  let value;
  try {
    value = JSON.parse(body.toString("utf8"));
  } catch (e) {
    note(x, `the ${contentType} body is not JSON: ${e.message}`);
    return;
  }
  const validate = validatorAt(sub(responsePtr, "content", contentType, "schema"));
  if (!validate(value)) {
    const err = validate.errors[0];
    const extra = err.params && err.params.additionalProperty ? ` (${err.params.additionalProperty})` : "";
    note(x, `body ${err.instancePath || "/"}: ${err.message}${extra}`);
  }
}

main();
