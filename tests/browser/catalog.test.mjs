#!/usr/bin/env node
// The web catalog in a real browser: headless Chromium (Debian's) driven by playwright-core,
// against a real idmatd on port 0 with a temporary data directory and a fixture project made
// here (fixture.mjs). Any console error or page error fails the test.
//
//   node tests/browser/catalog.test.mjs --idmatd build/server/idmatd --shots DIR
//
// Exits 77 (ctest's SKIP_RETURN_CODE) when no Chromium can be found; --shots DIR receives the
// screenshots the README shows (copy them to docs/ to refresh those).
import { spawn } from "node:child_process";
import { createRequire } from "node:module";
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { after, before, test } from "node:test";
import assert from "node:assert/strict";
import { dataset, MATERIALS } from "./fixture.mjs";

const args = process.argv.slice(2);
const opt = (name, dflt) => (args.includes(name) ? args[args.indexOf(name) + 1] : dflt);
const IDMATD = opt("--idmatd", "build/server/idmatd");
const SHOTS = opt("--shots", null);
const CHROMIUM = [process.env.CHROMIUM, "/usr/bin/chromium", "/usr/lib/chromium/chromium", "/usr/bin/chromium-browser"]
  .find((p) => p && existsSync(p));
if (!CHROMIUM) {
  console.log("catalog browser test: no chromium found (scripts/install-deps.sh installs it): skipped");
  process.exit(77);
}
// playwright-core is the catalog's (web/package-lock.json pins it), installed with its build
const { chromium } = createRequire(new URL("../../web/package.json", import.meta.url))("playwright-core");

const PROJECT = "Showroom";
const FIRST = MATERIALS.slice(0, 4); // the fixture project; the upload brings MATERIALS[4]
const BACKGROUND = [0x2b, 0x2f, 0x33]; // preview.js's scene background

let server, base, admin, writeToken, dataDir, browser;
let serverLog = ""; // idmatd's stderr: its log, and any sanitizer report
const problems = []; // console errors and page errors, of every page

async function startServer() {
  dataDir = mkdtempSync(join(tmpdir(), "idmatd-browser-"));
  const portFile = `${dataDir}.port`;
  const log = join(`${dataDir}.log`);
  server = spawn(IDMATD, ["serve", "--port", "0", "--port-file", portFile, "--data-dir", dataDir, "--threads", "4"],
    { stdio: ["ignore", "ignore", "pipe"] });
  server.stderr.on("data", (d) => (serverLog += d));
  server.on("exit", (code) => {
    if (code) writeFileSync(log, serverLog);
  });
  for (let i = 0; i < 1000; i++) {
    if (existsSync(portFile)) {
      const port = parseInt(readFileSync(portFile, "utf8"), 10);
      if (port > 0) {
        rmSync(portFile);
        base = `http://127.0.0.1:${port}`;
        admin = readFileSync(join(dataDir, "admin.token"), "utf8").trim();
        return;
      }
    }
    if (server.exitCode !== null) throw new Error(`idmatd exited: ${serverLog}`);
    await new Promise((r) => setTimeout(r, 10));
  }
  throw new Error("idmatd wrote no port file within 10 s");
}

async function call(method, path, body, type = "application/json", token = admin) {
  const res = await fetch(base + path, {
    method,
    headers: { Authorization: `Bearer ${token}`, "Content-Type": type },
    body,
  });
  const text = await res.text();
  return { status: res.status, json: text ? JSON.parse(text) : null };
}

before(async () => {
  await startServer();
  let r = await call("POST", "/v1/projects", JSON.stringify({ Name: PROJECT, Title: "Showroom samples", Visibility: "public" }));
  assert.equal(r.status, 201, JSON.stringify(r.json));
  r = await call("PUT", `/v1/projects/${PROJECT}/dataset`, dataset(FIRST), "application/zip");
  assert.equal(r.status, 200, JSON.stringify(r.json));
  r = await call("POST", "/v1/tokens", JSON.stringify({ scope: "write", project: PROJECT, name: "browser" }));
  assert.equal(r.status, 201, JSON.stringify(r.json));
  writeToken = r.json.token;
  browser = await chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
  });
  if (SHOTS) mkdirSync(SHOTS, { recursive: true });
});

after(async () => {
  await browser?.close();
  // a daemon that misbehaved fails the test: its exit status (a leak report makes it non-zero
  // in the sanitizer build) and any sanitizer report in its log
  if (server && server.exitCode === null) {
    const exited = new Promise((r) => server.once("exit", (code, signal) => r({ code, signal })));
    server.kill("SIGTERM");
    const { code, signal } = await exited;
    assert.equal(code, 0, `idmatd exited with ${code ?? signal}:\n${serverLog.slice(-4000)}`);
  }
  assert.doesNotMatch(serverLog, /runtime error:|ERROR: (Address|Leak)Sanitizer/, serverLog.slice(-4000));
  if (dataDir) rmSync(dataDir, { recursive: true, force: true });
  assert.deepEqual(problems, [], "console or page errors");
});

async function open(hash, viewport = { width: 1280, height: 900 }) {
  const context = await browser.newContext({ viewport, deviceScaleFactor: 1 });
  const page = await context.newPage();
  page.on("console", (m) => {
    if (m.type() === "error") problems.push(`${hash}: console: ${m.text()}`);
  });
  page.on("pageerror", (e) => problems.push(`${hash}: page error: ${e.message}`));
  await page.goto(`${base}/${hash}`);
  return page;
}

async function thumbnailsLoaded(page) {
  await page.waitForFunction(() => {
    const imgs = [...document.querySelectorAll("#grid img.thumb")];
    return imgs.length > 0 && imgs.every((i) => i.complete && i.naturalWidth > 0);
  });
  return page.$$eval("#grid > li", (lis) => lis.map((li) => ({
    name: li.dataset.material,
    alt: li.querySelector("img")?.alt,
    width: li.querySelector("img")?.naturalWidth,
    tags: li.querySelector(".tags")?.textContent,
  })));
}

// The colour of the screenshot png at its centre, decoded by the browser itself.
async function centreColour(page, png) {
  return page.evaluate(async (b64) => {
    const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const bmp = await createImageBitmap(new Blob([bytes], { type: "image/png" }));
    const c = new OffscreenCanvas(bmp.width, bmp.height);
    const g = c.getContext("2d");
    g.drawImage(bmp, 0, 0);
    return [...g.getImageData(bmp.width >> 1, bmp.height >> 1, 1, 1).data.slice(0, 3)];
  }, png.toString("base64"));
}

test("the project list links to the project, whose grid shows every material's thumbnail", async () => {
  const page = await open("");
  await page.getByRole("link", { name: /Showroom samples/ }).click();
  const cards = await thumbnailsLoaded(page);
  assert.deepEqual(cards.map((c) => c.name).sort(), FIRST.map((m) => m.name).sort());
  for (const c of cards) {
    assert.ok(c.width > 0, `${c.name}: the thumbnail decoded`);
    assert.match(c.alt, new RegExp(c.name), "the thumbnail has an alt text naming the material");
    assert.match(c.tags, /pbr/, "the profile is shown");
  }
  const oak = cards.find((c) => c.name === "OakNatural");
  assert.match(oak.tags, /wood/);
  assert.match(oak.tags, /mat oak/);
  if (SHOTS) await page.screenshot({ path: join(SHOTS, "catalog-grid.png") });
  await page.context().close();
});

test("the taxonomy filters narrow the grid to what /v1/materials finds", async () => {
  const page = await open(`#/p/${PROJECT}`);
  await thumbnailsLoaded(page);
  await page.selectOption("#f-class", "wood");
  await page.fill("#f-rou_max", "0.4");
  await page.getByRole("button", { name: "Search" }).click();
  await page.waitForFunction(() => /material/.test(document.getElementById("grid-status")?.textContent || "") && !document.querySelector("#grid li[data-material=OakNatural]"));
  const names = await page.$$eval("#grid > li", (lis) => lis.map((li) => li.dataset.material));
  assert.deepEqual(names, ["TeakOiled"], "wood with rou <= 0.4: only the teak (oak is 0.45)");
  assert.match(page.url(), /class=wood/, "the search is in the URL, so it can be shared");
  await page.fill("#f-rou_max", "");
  await page.selectOption("#f-class", "cover");
  await page.getByRole("button", { name: "Search" }).click();
  await page.waitForFunction(() => document.querySelector("#grid li")?.dataset.material === "VelvetTeal");
  assert.deepEqual(await page.$$eval("#grid > li", (l) => l.map((x) => x.dataset.material)), ["VelvetTeal"]);
  await page.context().close();
});

test("the grid pages with the search cursor", async () => {
  const page = await open(`#/p/${PROJECT}?limit=3`);
  await thumbnailsLoaded(page);
  const count = () => page.$$eval("#grid > li", (l) => l.length);
  assert.equal(await count(), 3);
  await page.getByRole("button", { name: "More materials" }).click();
  await page.waitForFunction((n) => document.querySelectorAll("#grid > li").length === n, FIRST.length);
  assert.ok(await page.getByRole("button", { name: "More materials" }).isHidden(), "no more after the last page");
  const names = await page.$$eval("#grid > li", (l) => l.map((x) => x.dataset.material));
  assert.deepEqual([...names].sort(), FIRST.map((m) => m.name).sort(), "each material once");
  await page.context().close();
});

test("keyboard alone reaches a material from the grid", async () => {
  const page = await open(`#/p/${PROJECT}`);
  await thumbnailsLoaded(page);
  const link = page.locator("#grid li[data-material=MarbleCarrara] a");
  for (let i = 0; i < 40 && !(await link.evaluate((a) => a === document.activeElement)); i++) await page.keyboard.press("Tab");
  assert.ok(await link.evaluate((a) => a === document.activeElement), "Tab reaches the card");
  await page.keyboard.press("Enter");
  await page.waitForFunction(() => document.querySelector("h1")?.textContent === "MarbleCarrara");
  await page.context().close();
});

test("the material page lists every parameter, the resolved view and each map with its images; its 3D preview renders the glTF export at true scale; it fits a phone", async () => {
  const page = await open(`#/p/${PROJECT}/m/VelvetTeal`);
  await page.waitForSelector("#maps li[data-map]");
  const maps = await page.$$eval("#maps li[data-map]", (lis) => lis.map((li) => ({
    map: li.dataset.map,
    heading: li.querySelector("h3").textContent,
    alt: li.querySelector("img").alt,
    files: [...li.querySelectorAll("tbody tr")].map((tr) => [...tr.children].map((td) => td.textContent)),
    link: li.querySelector("tbody a")?.getAttribute("href"),
  })));
  assert.deepEqual(maps.map((m) => m.map).sort(), ["diffuse", "normals", "roughness", "sheen"]);
  for (const m of maps) {
    assert.match(m.heading, /VelvetPile/);
    assert.match(m.alt, new RegExp(`VelvetPile: ${m.map} map`));
    assert.equal(m.files.length, 1, `${m.map}: its one stored image`);
    const [file, res, pixels, format, , warnings] = m.files[0];
    assert.equal(file, `${m.map}_std.png`);
    assert.equal(res, "std");
    assert.equal(pixels, "256 × 256");
    assert.equal(format, "png");
    assert.match(warnings, /not near 1024/, "the image's warnings are shown");
    const dl = await fetch(base + m.link);
    assert.equal(dl.status, 200, `${m.map}: the download link works`);
  }
  const text = await page.locator("main").textContent();
  assert.match(text, /Metamaterial\s*VelvetTealClass/, "the material's own parameters");
  assert.match(text, /Profile\s*pbr/, "the resolved view");

  await page.waitForFunction(() => ["ready", "mismatch", "error"].includes(document.getElementById("preview")?.dataset.state), null, { timeout: 60000 });
  const state = await page.$eval("#preview", (c) => c.dataset.state);
  assert.equal(state, "ready", await page.locator("#preview-caption").textContent());
  const got = await page.$eval("#preview", (c) => c.dataset.maps);
  for (const m of ["base colour", "normals", "roughness", "sheen"]) assert.match(got, new RegExp(m), `three.js got the ${m} map from the glTF`);
  assert.match(await page.locator("#preview-caption").textContent(), /cushion: texture repeats 3 × 3/, "0.6 m of a 0.2 m patch: true scale");
  const centre = await centreColour(page, await page.locator("#preview").screenshot());
  assert.ok(centre.some((v, i) => Math.abs(v - BACKGROUND[i]) > 12), `the centre of the preview is not the background colour (${centre})`);
  if (SHOTS) await page.screenshot({ path: join(SHOTS, "catalog-material.png") });
  // the arrow keys turn the view (OrbitControls) and nothing breaks
  await page.focus("#preview");
  await page.keyboard.press("ArrowLeft");

  await page.setViewportSize({ width: 375, height: 740 });
  await page.waitForFunction(() => window.innerWidth === 375);
  const [scroll, width] = await page.evaluate(() => [document.documentElement.scrollWidth, window.innerWidth]);
  assert.ok(scroll <= width, `at phone width the page is ${scroll} px wide in a ${width} px window`);
  await page.context().close();
});

test("with a write token: a dropped archive uploads with progress and shows the import report; a dropped image lands in its texture", async () => {
  const page = await open(`#/p/${PROJECT}`);
  await page.fill("#token-input", writeToken);
  await page.click("#token-save");
  assert.equal(await page.evaluate(() => sessionStorage.getItem("idmatd.token")), writeToken);
  assert.ok(!page.url().includes(writeToken), "the token is never in the URL");
  await page.waitForSelector(".drop");
  const zipped = dataset([MATERIALS[4]]).toString("base64");
  // a real drop event with the archive, as a file dragged from the desktop makes
  const drop = async (selector, b64, name, type) => {
    const dt = await page.evaluateHandle(({ b64, name, type }) => {
      const dt = new DataTransfer();
      dt.items.add(new File([Uint8Array.from(atob(b64), (c) => c.charCodeAt(0))], name, { type }));
      return dt;
    }, { b64, name, type });
    await page.dispatchEvent(selector, "drop", { dataTransfer: dt });
  };
  await page.evaluate(() => {
    // what the progress bar showed on its way, read by the test afterwards
    window.__progress = [];
    const p = document.querySelector(".drop progress");
    const seen = () => window.__progress.push(p.value);
    setInterval(seen, 5);
  });
  await drop(".drop", zipped, "alu.zip", "application/zip");
  await page.waitForSelector(".import-report", { timeout: 20000 });
  const report = await page.locator(".import-report").textContent();
  assert.match(report, /Imported into Showroom \(merge\)/);
  const images = Object.keys(MATERIALS[4].maps()).length;
  assert.match(report, new RegExp(`images\\s*${images}\\s*0\\s*0\\s*0`), `images: ${images} created`);
  const progress = await page.evaluate(() => window.__progress);
  assert.equal(progress.at(-1), 1, "the bar ends full");
  assert.ok(progress.some((v) => v > 0 && v < 1), `the bar moved through the upload (${[...new Set(progress)]})`);
  await page.getByRole("link", { name: "Show the materials now" }).click();
  await page.waitForSelector("#grid li[data-material=AluBrushed]");
  // with a token, thumbnails are fetched with it (a private project's need it) and shown as blobs
  await page.waitForFunction(() => {
    const img = document.querySelector("#grid li[data-material=AluBrushed] img");
    return img?.complete && img.naturalWidth > 0 && img.src.startsWith("blob:");
  });

  // an image to a texture, on the material page
  await page.goto(`${base}/#/p/${PROJECT}/m/MarbleCarrara`);
  await page.waitForSelector("#maps li[data-map=roughness] .drop");
  const { png } = await import("./fixture.mjs");
  const img = png(64, 64, 1, (x, y) => [((x ^ y) & 8) ? 0.2 : 0.7]).toString("base64");
  await drop("#maps li[data-map=roughness] .drop", img, "rough.png", "image/png");
  await page.waitForFunction(() => /Stored roughness_std\.png: 64 × 64/.test(document.querySelector("#maps li[data-map=roughness] [role=status]").textContent));
  const r = await call("GET", `/v1/projects/${PROJECT}/textures/CarraraSlab/images`);
  const stored = r.json.items.find((i) => i.file === "roughness_std.png");
  assert.equal(stored.width, 64, "the dropped image replaced the texture's roughness map");
  await page.context().close();
});
