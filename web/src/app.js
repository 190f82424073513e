// The idmatd web catalog: a project list, a project's materials as a grid (search with the
// taxonomy filters of /v1/materials), a material page with its maps and a 3D preview, and for a
// visitor with a write token the upload of data sets and images. Pages are chosen by the URL's
// fragment (#/p/{project}/m/{material}), so the server serves one page, /.
import {
  ApiError,
  enc,
  getJson,
  materialPath,
  projectPath,
  putWithProgress,
  setToken,
  showImage,
  texturePath,
  token,
} from "./api.js";
import { h, clear, fmtBytes, fmtNum } from "./dom.js";
import { showPreview, stopPreview } from "./preview.js";

const main = document.getElementById("main");

// ---- the token ------------------------------------------------------------------------------

function tokenUi() {
  const form = document.getElementById("token-form");
  const input = document.getElementById("token-input");
  const forget = document.getElementById("token-forget");
  const state = document.getElementById("token-state");
  const show = () => {
    const has = !!token();
    forget.hidden = !has;
    input.hidden = has;
    document.getElementById("token-save").hidden = has;
    state.textContent = has ? "token in use (this tab only)" : "";
  };
  form.addEventListener("submit", (e) => {
    e.preventDefault();
    const v = input.value.trim();
    if (!v) return;
    setToken(v);
    input.value = "";
    show();
    route();
  });
  forget.addEventListener("click", () => {
    setToken(null);
    show();
    route();
    input.focus();
  });
  show();
}

// ---- pages ----------------------------------------------------------------------------------

function page(title, ...children) {
  stopPreview();
  clear(main);
  document.title = `${title} · idmatd catalog`;
  main.append(h("h1", {}, title), ...children);
  main.focus({ preventScroll: true });
}

function failure(err) {
  const text =
    err instanceof ApiError
      ? `${err.status}: ${err.message}${err.status === 401 || err.status === 403 ? " (a token may be needed)" : ""}`
      : String(err.message || err);
  return h("p", { class: "error", role: "alert" }, text);
}

async function projectList() {
  page("Projects");
  const list = h("ul", { class: "cards", "aria-label": "Projects" });
  main.append(list);
  let next = "/v1/projects?limit=100";
  try {
    while (next) {
      const data = await getJson(next);
      for (const p of data.items) {
        const counts = p.counts ? `${p.counts.materials ?? 0} materials` : "";
        list.append(
          h("li", { class: "card" },
            h("a", { href: `#/p/${enc(p.Name)}` },
              h("div", { class: "meta" },
                h("div", { class: "name" }, p.Title || p.Name),
                h("div", { class: "muted" }, p.Name),
                h("ul", { class: "tags" }, h("li", {}, p.Visibility), counts && h("li", {}, counts))))));
      }
      next = data.next;
    }
    if (!list.children.length) main.append(h("p", { class: "muted" }, "No project is visible."));
  } catch (err) {
    main.append(failure(err));
  }
}

// The search filters of /v1/materials, as form fields: [param, label, kind].
const FILTERS = [
  ["q", "Words", "text"],
  ["class", "Class", ["", "wood", "metal", "plastic", "mineral", "cover", "transparent", "other"]],
  ["mat", "Material (mat)", "text"],
  ["coa", "Coating (coa)", "text"],
  ["rou_min", "Roughness ≥", "num"],
  ["rou_max", "Roughness ≤", "num"],
  ["bri_min", "Brightness ≥", "num"],
  ["bri_max", "Brightness ≤", "num"],
  ["profile", "Profile", ["", "pbr", "phong"]],
  ["has_map", "Has map", ["", "diffuse", "normals", "roughness", "metalness", "sheen", "alpha"]],
];

function filterForm(params, onSearch) {
  const form = h("form", { class: "filters", role: "search", "aria-label": "Filter materials" });
  for (const [key, label, kind] of FILTERS) {
    const id = `f-${key}`;
    let field;
    if (Array.isArray(kind)) {
      field = h("select", { id, name: key }, ...kind.map((v) => h("option", { value: v }, v || "any")));
    } else {
      field = h("input", { id, name: key, type: kind === "num" ? "number" : "search" });
      if (kind === "num") Object.assign(field, { min: 0, max: 1, step: 0.05 });
    }
    field.value = params.get(key) || "";
    form.append(h("label", { for: id }, label, field));
  }
  form.append(h("button", { type: "submit" }, "Search"));
  form.addEventListener("submit", (e) => {
    e.preventDefault();
    const q = new URLSearchParams();
    for (const [k, v] of new FormData(form)) if (String(v).trim() !== "") q.set(k, String(v).trim());
    onSearch(q);
  });
  return form;
}

function materialCard(hit) {
  const img = h("img", { class: "thumb", alt: `${hit.name}: diffuse map`, width: 256, height: 256 });
  const thumb = hit.links.thumbnail ? img : h("div", { class: "nothumb", "aria-hidden": "true" }, "no diffuse map");
  if (hit.links.thumbnail) showImage(img, hit.links.thumbnail);
  const tax = hit.taxonomy || {};
  const tags = [hit.profile, hit.class, tax.mat && `mat ${tax.mat}`, tax.coa && `coa ${tax.coa}`,
    tax.rou !== undefined && `rou ${fmtNum(tax.rou)}`].filter(Boolean);
  return h("li", { class: "card", "data-material": hit.name },
    h("a", { href: `#/p/${enc(hit.project)}/m/${enc(hit.name)}` }, thumb,
      h("div", { class: "meta" },
        h("div", { class: "name" }, hit.name),
        h("div", { class: "muted" }, hit.project),
        h("ul", { class: "tags", "aria-label": "Profile and taxonomy" }, ...tags.map((t) => h("li", {}, t))))));
}

// The grid of a search: cursor pages of /v1/materials, "More" follows `next`.
async function materialGrid(title, fixed, params, hashBase, extra) {
  page(title);
  if (extra) main.append(extra);
  main.append(filterForm(params, (q) => {
    location.hash = `${hashBase}${q.toString() ? `?${q}` : ""}`;
  }));
  const status = h("p", { class: "muted", id: "grid-status", role: "status", "aria-live": "polite" }, "Searching…");
  const grid = h("ul", { class: "cards", id: "grid", "aria-label": "Materials" });
  const more = h("button", { type: "button", class: "more secondary", hidden: true }, "More materials");
  main.append(status, grid, more);
  const q = new URLSearchParams(params);
  for (const [k, v] of Object.entries(fixed)) q.set(k, v);
  if (!q.has("limit")) q.set("limit", "24");
  let next = `/v1/materials?${q}`;
  let shown = 0;
  const load = async () => {
    more.disabled = true;
    try {
      const data = await getJson(next);
      for (const hit of data.items) grid.append(materialCard(hit));
      shown += data.items.length;
      next = data.next;
      status.textContent = shown ? `${shown} material${shown === 1 ? "" : "s"}${next ? " so far" : ""}` : "No material matches.";
      more.hidden = !next;
    } catch (err) {
      status.replaceWith(failure(err));
    }
    more.disabled = false;
  };
  more.addEventListener("click", load);
  await load();
}

async function projectPage(project, params) {
  let info = null;
  try {
    info = await getJson(projectPath(project));
  } catch (err) {
    page(project, failure(err));
    return;
  }
  const extra = h("div", {},
    h("p", { class: "muted" }, `${info.Name} · ${info.Visibility} · revision ${info.revision} · `,
      h("a", { href: `${projectPath(project)}/dataset`, download: `${project}.zip` }, "download the data set")),
    token() ? datasetDrop(project) : null);
  await materialGrid(info.Title || project, { project }, params, `#/p/${enc(project)}`, extra);
}

// ---- uploads --------------------------------------------------------------------------------

function dropZone(label, accept, onFile) {
  const input = h("input", { type: "file", accept, class: "visually-hidden", id: `file-${Math.random().toString(36).slice(2)}` });
  const zone = h("div", { class: "drop" },
    h("p", {}, label, " ",
      h("label", { for: input.id, class: "linklike" }, h("span", {}, "or choose a file")), input));
  const progress = h("progress", { max: 1, value: 0, hidden: true, "aria-label": "Upload progress" });
  const out = h("div", { role: "status", "aria-live": "polite" });
  zone.append(progress, out);
  const take = (file) => {
    if (file) onFile(file, progress, out);
  };
  zone.addEventListener("dragover", (e) => {
    e.preventDefault();
    zone.classList.add("over");
  });
  zone.addEventListener("dragleave", () => zone.classList.remove("over"));
  zone.addEventListener("drop", (e) => {
    e.preventDefault();
    zone.classList.remove("over");
    take(e.dataTransfer.files[0]);
  });
  input.addEventListener("change", () => take(input.files[0]));
  return zone;
}

function archiveType(file) {
  if (/\.zip$/i.test(file.name)) return "application/zip";
  if (/\.(tgz|tar\.gz)$/i.test(file.name)) return "application/gzip";
  if (/\.tar$/i.test(file.name)) return "application/x-tar";
  return "application/octet-stream";
}

function reportView(report) {
  const row = (what, c) => h("tr", {}, h("th", { scope: "row" }, what),
    ...["created", "replaced", "unchanged", "deleted"].map((k) => h("td", {}, String(c[k]))));
  const t = h("table", { class: "report" },
    h("caption", {}, `Imported into ${report.project} (${report.mode}), revision ${report.revision}, ${report.entries} entries, ${fmtNum(report.seconds)} s`),
    h("thead", {}, h("tr", {}, h("th", {}, ""), ...["created", "replaced", "unchanged", "deleted"].map((k) => h("th", { scope: "col" }, k)))),
    h("tbody", {}, row("entities", report.entities), row("images", report.images)));
  const warnings = report.warnings.length
    ? h("ul", { class: "warn" }, ...report.warnings.map((w) => h("li", {}, `${w.entry}: ${w.message} (${w.rule})`)))
    : h("p", { class: "muted" }, "No warning.");
  return h("div", { class: "import-report" }, t, warnings);
}

function problemView(p) {
  return h("div", { class: "error", role: "alert" },
    h("p", {}, `${p?.status ?? ""} ${p?.detail || p?.title || "the server refused it"}`),
    p?.errors?.length ? h("ul", {}, ...p.errors.map((e) => h("li", {}, `${e.entry || e.pointer || e.name || ""}: ${e.detail || e.message || ""} (${e.rule || ""})`))) : null);
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function datasetDrop(project) {
  return dropZone("Drop a data-set archive (zip, tar, tar.gz) here to import it (merge).", ".zip,.tar,.tgz,.gz",
    async (file, progress, out) => {
      clear(out);
      progress.hidden = false;
      progress.value = 0;
      out.append(h("p", {}, `Uploading ${file.name} (${fmtBytes(file.size)})…`));
      try {
        const put = await putWithProgress(`${projectPath(project)}/dataset?mode=merge&async=1`, file,
          archiveType(file), (done, total) => {
            progress.value = total ? (done / total) * 0.5 : 0;
          });
        if (put.status !== 202) {
          progress.hidden = true;
          clear(out);
          out.append(put.status === 200 ? reportView(put.json) : problemView(put.json));
          return;
        }
        let rec = put.json;
        const where = put.location || rec.links.self;
        while (rec.state === "queued" || rec.state === "running") {
          progress.value = 0.5 + (rec.total ? (rec.processed / rec.total) * 0.5 : 0);
          clear(out);
          out.append(h("p", {}, `Import ${rec.state}: ${rec.processed} of ${rec.total || "?"} entries`));
          await sleep(250);
          rec = await getJson(where);
        }
        progress.value = 1;
        clear(out);
        out.append(rec.state === "done" ? reportView(rec.report) : problemView(rec.problem));
        if (rec.state === "done") {
          out.append(h("p", {}, h("a", { href: `#/p/${enc(project)}?r=${rec.report.revision}` }, "Show the materials now")));
        }
      } catch (err) {
        out.append(failure(err));
      }
    });
}

// ---- the material page ----------------------------------------------------------------------

const MAP_PARAMS = ["DiffuseMap", "NormalMap", "RoughnessMap", "MetalnessMap", "SheenMap", "AlphaMap",
  "DiffuseDeltaMap", "RoughnessDeltaMap"];

function valueText(v) {
  if (v === null || v === undefined) return "";
  if (typeof v === "object") {
    if ("Red" in v && "Green" in v && "Blue" in v) return `R ${fmtNum(v.Red)} G ${fmtNum(v.Green)} B ${fmtNum(v.Blue)}`;
    return JSON.stringify(v);
  }
  return typeof v === "number" ? fmtNum(v) : String(v);
}

function paramTable(caption, doc, skip = []) {
  const rows = Object.entries(doc).filter(([k]) => !skip.includes(k));
  return h("table", {},
    h("caption", { class: "visually-hidden" }, caption),
    h("tbody", {}, ...rows.map(([k, v]) => h("tr", {}, h("th", { scope: "row" }, k), h("td", {}, valueText(v))))));
}

function mappingText(m) {
  const x = m.Mapping;
  return `scale ${fmtNum(x.ScaleS)} × ${fmtNum(x.ScaleT)}, rotation ${fmtNum(x.Rotation)}°, offset ${fmtNum(x.TranslationS)}, ${fmtNum(x.TranslationT)} (${m.MappingSource}${m.MappingName ? ` ${m.MappingName}` : ""}${m.GeneratedFrom ? ` from ${m.GeneratedFrom}` : ""})`;
}

async function mapView(project, param, m, images) {
  const own = images.filter((i) => i.map === m.Map);
  const thumb = h("img", { alt: `${m.Texture}: ${m.Map} map`, width: 96, height: 96 });
  showImage(thumb, `${texturePath(project, m.Texture)}/images/${m.Map}_low`);
  const rows = own.map((i) => h("tr", {},
    h("td", {}, h("a", { href: i.links.self, download: i.file }, i.file)),
    h("td", {}, i.res), h("td", {}, `${i.width} × ${i.height}`), h("td", {}, i.format),
    h("td", {}, fmtBytes(i.bytes)),
    h("td", { class: i.warnings?.length ? "warn" : "muted" }, i.warnings?.length ? i.warnings.map((w) => `${w.message || w.detail} (${w.rule})`).join("; ") : "none")));
  const li = h("li", { class: "map", "data-map": m.Map },
    thumb,
    h("h3", {}, `${param}: ${m.Texture}`),
    h("p", { class: "muted" }, mappingText(m)),
    h("table", {},
      h("caption", { class: "visually-hidden" }, `${m.Map} images of ${m.Texture}`),
      h("thead", {}, h("tr", {}, ...["file", "res", "pixels", "format", "size", "warnings"].map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, ...(rows.length ? rows : [h("tr", {}, h("td", { colspan: 6, class: "muted" }, "no image stored"))]))));
  if (token()) li.append(imageDrop(project, m.Texture, m.Map));
  return li;
}

function imageDrop(project, texture, map) {
  return dropZone(`Drop an image for ${texture}'s ${map} map (std resolution).`, "image/png,image/jpeg,image/webp",
    async (file, progress, out) => {
      clear(out);
      const ext = { "image/png": "png", "image/jpeg": "jpg", "image/webp": "webp" }[file.type];
      if (!ext) {
        out.append(h("p", { class: "error", role: "alert" }, `${file.name}: not a PNG, JPEG or WebP image`));
        return;
      }
      progress.hidden = false;
      const name = `${map}_std.${ext}`;
      try {
        const put = await putWithProgress(`${texturePath(project, texture)}/images/${name}`, file, file.type,
          (done, total) => {
            progress.value = total ? done / total : 0;
          });
        progress.value = 1;
        if (put.status === 200 || put.status === 201) {
          const w = put.json?.warnings?.length ? ` Warnings: ${put.json.warnings.map((x) => `${x.message || x.detail} (${x.rule})`).join("; ")}` : "";
          out.append(h("p", {}, `Stored ${name}: ${put.json?.width} × ${put.json?.height}, ${fmtBytes(put.json?.bytes || file.size)}.${w}`));
        } else {
          out.append(problemView(put.json));
        }
      } catch (err) {
        out.append(failure(err));
      }
    });
}

async function materialPage(project, name) {
  page(name);
  const back = h("p", {}, h("a", { href: `#/p/${enc(project)}` }, `← ${project}`));
  main.prepend(back);
  let doc, resolved;
  try {
    [doc, resolved] = await Promise.all([getJson(materialPath(project, name)), getJson(`${materialPath(project, name)}/resolved`)]);
  } catch (err) {
    main.append(failure(err));
    return;
  }
  const r = resolved.resolved;
  const preview = h("figure", { class: "preview" },
    h("canvas", { id: "preview", tabindex: "0", role: "img", "aria-label": `3D preview of ${name} on a sphere and a cushion; drag or use Shift and the arrow keys to turn it, the arrow keys to move it` }),
    h("figcaption", { id: "preview-caption" }, "Loading the glTF export…"));
  const left = h("section", { "aria-labelledby": "h-preview" }, h("h2", { id: "h-preview" }, "Preview"), preview,
    h("p", {}, h("a", { href: `${materialPath(project, name)}/gltf`, download: `${name}.gltf` }, "glTF"), " · ",
      h("a", { href: `${materialPath(project, name)}/gltf?embed=glb`, download: `${name}.glb` }, "GLB")));
  const right = h("section", { "aria-labelledby": "h-params" },
    h("h2", { id: "h-params" }, "Parameters"), paramTable("The material's own parameters", doc.document || doc, ["Name"]),
    h("h2", {}, "Resolved"), paramTable("The effective material", r, MAP_PARAMS),
    resolved.warnings.length ? h("ul", { class: "warn" }, ...resolved.warnings.map((w) => h("li", {}, `${w.detail || w.message} (${w.rule})`))) : null);
  main.append(h("div", { class: "material" }, left, right));
  const maps = h("ul", { class: "maps", id: "maps", "aria-label": "Maps" });
  main.append(h("h2", {}, "Maps"), maps);
  const textures = [...new Set(MAP_PARAMS.filter((p) => r[p]).map((p) => r[p].Texture))];
  const lists = {};
  await Promise.all(textures.map(async (t) => {
    try {
      lists[t] = (await getJson(`${texturePath(project, t)}/images`)).items;
    } catch {
      lists[t] = [];
    }
  }));
  for (const p of MAP_PARAMS) if (r[p]) maps.append(await mapView(project, p, r[p], lists[r[p].Texture]));
  if (!maps.children.length) maps.append(h("li", { class: "muted" }, "This material has no map."));
  showPreview(document.getElementById("preview"), document.getElementById("preview-caption"), project, name);
}

// ---- the router -----------------------------------------------------------------------------

async function route() {
  const hash = location.hash.replace(/^#/, "") || "/";
  const [path, query] = hash.split("?");
  const params = new URLSearchParams(query || "");
  const parts = path.split("/").filter(Boolean).map(decodeURIComponent);
  try {
    if (parts[0] === "p" && parts.length === 2) await projectPage(parts[1], params);
    else if (parts[0] === "p" && parts[2] === "m" && parts.length === 4) await materialPage(parts[1], parts[3]);
    else if (parts[0] === "search") await materialGrid("Search every project", {}, params, "#/search");
    else await projectList();
  } catch (err) {
    main.append(failure(err));
  }
}

tokenUi();
window.addEventListener("hashchange", route);
route();
