#!/usr/bin/env node
// The TypeScript contract test: generates types from openapi.yaml with openapi-typescript and
// compiles a dealer's program against them with tsc --strict --noEmit.
//
//   node tests/tools/check-dealer.mjs --openapi openapi.yaml --dealer dealer.ts --work DIR
//
// Fails (exit 1) when the program does not compile or when it hides a type behind a cast
// (`as unknown`, `as never`, `as any`, `<any>`, `: any`); exit 2 when a tool cannot run.
import { execFileSync } from "node:child_process";
import { mkdirSync, readFileSync, writeFileSync } from "node:fs";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, "")] = process.argv[i + 1];
if (!args.openapi || !args.dealer || !args.work) {
  process.stderr.write("usage: check-dealer.mjs --openapi openapi.yaml --dealer dealer.ts --work DIR\n");
  process.exit(2);
}
const bin = join(dirname(fileURLToPath(import.meta.url)), "node_modules", ".bin");
const work = resolve(args.work);
mkdirSync(work, { recursive: true });

const source = readFileSync(args.dealer, "utf8");
const casts = source
  .split("\n")
  .map((line, i) => [i + 1, line])
  .filter(([, line]) => /\bas\s+(unknown|never|any)\b|<any>|:\s*any\b/.test(line.replace(/\/\/.*$/, "")));
if (casts.length > 0) {
  for (const [n, line] of casts) process.stdout.write(`${args.dealer}:${n}: a cast that hides a type: ${line.trim()}\n`);
  process.exit(1);
}

function run(tool, argv) {
  try {
    return execFileSync(join(bin, tool), argv, { encoding: "utf8", stdio: ["ignore", "pipe", "pipe"] });
  } catch (e) {
    process.stdout.write(`${tool} ${argv.join(" ")} failed:\n${e.stdout || ""}${e.stderr || e.message}\n`);
    process.exit(1);
  }
}

const types = join(work, "idmatd-contract.d.ts");
run("openapi-typescript", [resolve(args.openapi), "--output", types]);
const tsconfig = join(work, "tsconfig.json");
writeFileSync(tsconfig, JSON.stringify({
  compilerOptions: {
    strict: true,
    noEmit: true,
    target: "es2022",
    module: "es2022",
    moduleResolution: "bundler",
    lib: ["es2022", "dom"],
    noUnusedLocals: false,
    skipLibCheck: false,
    types: [],
    paths: { "idmatd-contract": [types] },
  },
  files: [resolve(args.dealer)],
}, null, 2));
run("tsc", ["--project", tsconfig]);
process.stdout.write(`check-dealer: ${args.dealer} compiles under tsc --strict against the contract\n`);
