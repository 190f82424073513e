// The browser test's data sets, made at run time: zips of an index.json and `<T>.tex/` folders
// of generated, real-looking 256x256 PNG maps (diffuse, normals, roughness, metalness, sheen),
// written with node's zlib alone (a PNG encoder and a stored zip writer of a few lines each).
import { deflateSync } from "node:zlib";

const CRC_TABLE = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(buf) {
  let c = 0xffffffff;
  for (const b of buf) c = CRC_TABLE[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

// A PNG of w x h pixels of ch channels (3 RGB, 4 RGBA, 1 grey) from px(x, y) -> [values 0..1].
export function png(w, h, ch, px) {
  const raw = Buffer.alloc((w * ch + 1) * h);
  for (let y = 0; y < h; y++) {
    const row = y * (w * ch + 1);
    for (let x = 0; x < w; x++) {
      const v = px(x, y);
      for (let c = 0; c < ch; c++) raw[row + 1 + x * ch + c] = Math.max(0, Math.min(255, Math.round(v[c] * 255)));
    }
  }
  const chunk = (type, data) => {
    const len = Buffer.alloc(4);
    len.writeUInt32BE(data.length);
    const td = Buffer.concat([Buffer.from(type, "ascii"), data]);
    const crc = Buffer.alloc(4);
    crc.writeUInt32BE(crc32(td));
    return Buffer.concat([len, td, crc]);
  };
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(w, 0);
  ihdr.writeUInt32BE(h, 4);
  ihdr[8] = 8;
  ihdr[9] = { 1: 0, 3: 2, 4: 6 }[ch];
  return Buffer.concat([Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]), chunk("IHDR", ihdr),
    chunk("IDAT", deflateSync(raw)), chunk("IEND", Buffer.alloc(0))]);
}

// A zip (stored, no compression) of [name, bytes] entries.
export function zip(entries) {
  const locals = [], centrals = [];
  let offset = 0;
  for (const [name, data] of entries) {
    const n = Buffer.from(name, "utf8"), crc = crc32(data);
    const lh = Buffer.alloc(30);
    lh.writeUInt32LE(0x04034b50, 0); lh.writeUInt16LE(20, 4); lh.writeUInt16LE(0x0800, 6);
    lh.writeUInt16LE(0, 8); lh.writeUInt32LE(0x00210000, 10); lh.writeUInt32LE(crc, 14);
    lh.writeUInt32LE(data.length, 18); lh.writeUInt32LE(data.length, 22); lh.writeUInt16LE(n.length, 26);
    const ch = Buffer.alloc(46);
    ch.writeUInt32LE(0x02014b50, 0); ch.writeUInt16LE(20, 4); ch.writeUInt16LE(20, 6); ch.writeUInt16LE(0x0800, 8);
    ch.writeUInt16LE(0, 10); ch.writeUInt32LE(0x00210000, 12); ch.writeUInt32LE(crc, 16);
    ch.writeUInt32LE(data.length, 20); ch.writeUInt32LE(data.length, 24); ch.writeUInt16LE(n.length, 28);
    ch.writeUInt32LE(offset, 42);
    locals.push(lh, n, data);
    centrals.push(ch, n);
    offset += 30 + n.length + data.length;
  }
  const cd = Buffer.concat(centrals);
  const end = Buffer.alloc(22);
  end.writeUInt32LE(0x06054b50, 0); end.writeUInt16LE(entries.length, 8); end.writeUInt16LE(entries.length, 10);
  end.writeUInt32LE(cd.length, 12); end.writeUInt32LE(offset, 16);
  return Buffer.concat([...locals, cd, end]);
}

// ---- patterns: a height field h(u, v) in 0..1 per material, and maps made from it ----------

const S = 256;
function hash(x, y) {
  const s = Math.sin(x * 127.1 + y * 311.7) * 43758.5453;
  return s - Math.floor(s);
}
function noise(u, v, f) { // smooth value noise, tileable with period f
  const x = u * f, y = v * f, x0 = Math.floor(x), y0 = Math.floor(y), tx = x - x0, ty = y - y0;
  const at = (i, j) => hash(((x0 + i) % f + f) % f, ((y0 + j) % f + f) % f);
  const sx = tx * tx * (3 - 2 * tx), sy = ty * ty * (3 - 2 * ty);
  return (at(0, 0) * (1 - sx) + at(1, 0) * sx) * (1 - sy) + (at(0, 1) * (1 - sx) + at(1, 1) * sx) * sy;
}
const fbm = (u, v) => 0.5 * noise(u, v, 4) + 0.3 * noise(u, v, 8) + 0.2 * noise(u, v, 16);
const mix = (a, b, t) => a.map((x, i) => x + (b[i] - x) * t);

const PATTERNS = {
  // wood: rings bent by noise
  wood: (u, v) => 0.5 + 0.5 * Math.sin((u * 14 + 2.5 * fbm(u, v * 0.25)) * Math.PI * 2),
  // woven fabric: two thread directions
  weave: (u, v) => {
    const a = Math.sin(u * 64 * Math.PI), b = Math.sin(v * 64 * Math.PI);
    const over = (Math.floor(u * 32) + Math.floor(v * 32)) % 2;
    return 0.5 + 0.35 * (over ? a * a : b * b) + 0.15 * noise(u, v, 32);
  },
  // marble: veins
  marble: (u, v) => Math.pow(Math.abs(Math.sin((u + v + 1.6 * fbm(u, v)) * Math.PI * 3)), 0.3),
  // brushed metal: streaks along u
  brushed: (u, v) => 0.5 + 0.5 * (0.6 * noise(u * 0.02, v, 128) + 0.4 * noise(u, v, 64)),
};

function maps(pattern, colours, rough, extra = {}) {
  const hgt = PATTERNS[pattern];
  const hAt = (x, y) => hgt(((x % S) + S) % S / S, ((y % S) + S) % S / S);
  const out = {
    "diffuse_std.png": png(S, S, 3, (x, y) => mix(colours[0], colours[1], hAt(x, y))),
    "normals_std.png": png(S, S, 3, (x, y) => {
      const dx = (hAt(x + 1, y) - hAt(x - 1, y)) * 2, dy = (hAt(x, y + 1) - hAt(x, y - 1)) * 2;
      const l = Math.hypot(dx, dy, 1);
      return [0.5 - dx / l / 2, 0.5 + dy / l / 2, 0.5 + 0.5 / l];
    }),
    "roughness_std.png": png(S, S, 1, (x, y) => [rough[0] + (rough[1] - rough[0]) * hAt(x, y)]),
  };
  if (extra.metal) out["metalness_std.png"] = png(S, S, 1, () => [1]);
  if (extra.sheen) out["sheen_std.png"] = png(S, S, 4, (x, y) => [...extra.sheen, 0.6 + 0.2 * hAt(x, y)]);
  return out;
}

// The fixture project's materials: name, taxonomy, texture, maps.
export const MATERIALS = [
  { name: "OakNatural", tax: { mat: "oak", coa: "oi", rou: 0.45 }, tex: "OakGrain", patch: 0.6,
    colours: [[0.55, 0.38, 0.22], [0.78, 0.6, 0.4]],
    maps: () => maps("wood", [[0.55, 0.38, 0.22], [0.78, 0.6, 0.4]], [0.4, 0.6]) },
  { name: "TeakOiled", tax: { mat: "teak", coa: "oi", rou: 0.35 }, tex: "TeakGrain", patch: 0.8,
    colours: [[0.42, 0.24, 0.12], [0.6, 0.38, 0.2]],
    maps: () => maps("wood", [[0.42, 0.24, 0.12], [0.6, 0.38, 0.2]], [0.3, 0.5]) },
  { name: "VelvetTeal", tax: { mat: "velv", rou: 0.85 }, tex: "VelvetPile", patch: 0.2,
    colours: [[0.05, 0.3, 0.33], [0.12, 0.48, 0.5]],
    maps: () => maps("weave", [[0.05, 0.3, 0.33], [0.12, 0.48, 0.5]], [0.8, 0.95], { sheen: [0.5, 0.8, 0.8] }) },
  { name: "MarbleCarrara", tax: { mat: "marbl" }, tex: "CarraraSlab", patch: 1.2,
    colours: [[0.55, 0.56, 0.6], [0.94, 0.94, 0.93]],
    maps: () => maps("marble", [[0.55, 0.56, 0.6], [0.94, 0.94, 0.93]], [0.15, 0.3]) },
  { name: "AluBrushed", tax: { mat: "alu", coa: "an", rou: 0.3 }, tex: "BrushedAlu", patch: 0.3,
    colours: [[0.7, 0.71, 0.73], [0.86, 0.87, 0.88]],
    maps: () => maps("brushed", [[0.7, 0.71, 0.73], [0.86, 0.87, 0.88]], [0.25, 0.4], { metal: true }) },
];

const MAP_PARAMS = { diffuse: "DiffuseMap", normals: "NormalMap", roughness: "RoughnessMap", metalness: "MetalnessMap", sheen: "SheenMap" };

// A data-set zip of the given materials (of MATERIALS' shape).
export function dataset(materials) {
  const index = { Version: "1.2", Materials: [], Metamaterials: [], Textures: [] };
  const entries = [];
  for (const m of materials) {
    const files = m.maps();
    // the taxonomy is a metamaterial's (R-META); Diffuse the mean of the two colours (R-PAR-1)
    const [a, b] = m.colours;
    const mean = (i) => Math.round(((a[i] + b[i]) / 2) * 1000) / 1000;
    const mat = { Name: m.name, Metamaterial: `${m.name}Class`, Diffuse: { Red: mean(0), Green: mean(1), Blue: mean(2) } };
    index.Metamaterials.push({ Name: `${m.name}Class`, Taxonomy: m.tax });
    for (const f of Object.keys(files)) mat[MAP_PARAMS[f.split("_")[0]]] = m.tex;
    index.Materials.push(mat);
    index.Textures.push({ Name: m.tex, PatchSize: { Width: m.patch, Height: m.patch } });
    for (const [f, bytes] of Object.entries(files)) entries.push([`${m.tex}.tex/${f}`, bytes]);
  }
  return zip([["index.json", Buffer.from(JSON.stringify(index, null, 1))], ...entries]);
}
