// The material page's 3D preview: the server's glTF export (…/gltf) loaded by three.js's
// GLTFLoader, as it is: its material (base colour, normal, metallic-roughness, sheen, alpha,
// emissive, KHR_texture_transform) on its own sphere, and on a cushion of the same material.
// Each shape asks for the export with its own true-scale patch (`patch=W,H`, the metres its UV
// square spans), and the texture repeat three.js took from the glTF is checked against the
// mapping /resolved?patch= gives for the same patch: a difference is a bug in one of them.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { authHeaders, getJson, materialPath } from "./api.js";
import { fmtNum } from "./dom.js";

const SPHERE_RADIUS = 0.25; // the export's sphere is a unit sphere; shown 0.5 m across
// The sphere's UV square spans its circumference by half of it; the cushion's top its side.
const SPHERE_PATCH = [2 * Math.PI * SPHERE_RADIUS, Math.PI * SPHERE_RADIUS];
const CUSHION = { w: 0.6, d: 0.6, h: 0.16 };
const CUSHION_PATCH = [CUSHION.w, CUSHION.d];
const BACKGROUND = 0x2b2f33;

let current = null;

export function stopPreview() {
  if (!current) return;
  current.stop();
  current = null;
}

const patchParam = (p) => p.map((x) => x.toFixed(2)).join(",");

// A box whose top and bottom swell like a cushion's; UVs 0..1 across the top.
function cushionGeometry() {
  const g = new THREE.BoxGeometry(CUSHION.w, CUSHION.h, CUSHION.d, 32, 6, 32);
  const pos = g.attributes.position;
  for (let i = 0; i < pos.count; i++) {
    const x = pos.getX(i) / (CUSHION.w / 2), z = pos.getZ(i) / (CUSHION.d / 2);
    const swell = (1 - x ** 4) * (1 - z ** 4);
    pos.setY(i, pos.getY(i) * (0.35 + 0.65 * swell));
    pos.setX(i, pos.getX(i) * (1 - 0.04 * (1 - z * z)));
    pos.setZ(i, pos.getZ(i) * (1 - 0.04 * (1 - x * x)));
  }
  g.computeVertexNormals();
  g.computeTangents();
  return g;
}

// A small studio as an equirectangular light probe: a bright ceiling, a softbox, a dim floor.
// Small on purpose: three.js prefilters it on the CPU where there is no GPU (SwiftShader), and
// a room scene of 256 px cube faces costs seconds there.
function studioEnvironment() {
  const w = 64, h = 32, data = new Float32Array(w * h * 4);
  for (let y = 0; y < h; y++) {
    for (let x = 0; x < w; x++) {
      const up = 1 - (y + 0.5) / h; // 1 at the zenith, 0 at the nadir
      let v = 0.15 + 0.85 * Math.pow(up, 1.5);
      const dx = Math.abs(x - w * 0.375), dy = Math.abs(y - h * 0.3);
      if (dx < w * 0.07 && dy < h * 0.1) v = 6; // the softbox, front left and above
      const i = (y * w + x) * 4;
      data.set([v, v * 0.98, v * 0.95, 1], i);
    }
  }
  const tex = new THREE.DataTexture(data, w, h, THREE.RGBAFormat, THREE.FloatType);
  tex.mapping = THREE.EquirectangularReflectionMapping;
  tex.magFilter = tex.minFilter = THREE.LinearFilter;
  tex.needsUpdate = true;
  return tex;
}

function firstMesh(root) {
  let mesh = null;
  root.traverse((o) => {
    if (!mesh && o.isMesh) mesh = o;
  });
  return mesh;
}

// The texture repeat of the glTF's base colour (else normal) map against /resolved's mapping.
function checkScale(material, resolved, label) {
  const tex = material.map || material.normalMap || material.roughnessMap;
  const map = resolved.DiffuseMap || resolved.NormalMap || resolved.RoughnessMap;
  if (!tex || !map) return null;
  const want = [1 / map.Mapping.ScaleS, 1 / map.Mapping.ScaleT];
  const got = [tex.repeat.x, tex.repeat.y];
  const ok = Math.abs(got[0] - want[0]) < 1e-3 && Math.abs(got[1] - want[1]) < 1e-3;
  if (!ok) console.error(`preview: the glTF's texture repeat ${got} differs from /resolved's 1/Scale ${want} (${label})`);
  return { label, got, want, ok, source: map.MappingSource };
}

export async function showPreview(canvas, caption, project, name) {
  stopPreview();
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  renderer.toneMapping = THREE.NeutralToneMapping;
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(BACKGROUND);
  const env = studioEnvironment();
  scene.environment = env;
  scene.add(new THREE.DirectionalLight(0xffffff, 1.2).translateX(1).translateY(2).translateZ(1.5));
  const camera = new THREE.PerspectiveCamera(35, 4 / 3, 0.01, 50);
  camera.position.set(0, 0.8, 1.6);
  const controls = new OrbitControls(camera, canvas);
  controls.target.set(0, 0.2, 0);
  controls.update();
  controls.enableDamping = false;
  controls.listenToKeyEvents(canvas);
  controls.minDistance = 0.4;
  controls.maxDistance = 6;
  let stopped = false;
  const render = () => {
    if (stopped) return;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * renderer.getPixelRatio())) {
      renderer.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
    }
    renderer.render(scene, camera);
  };
  controls.addEventListener("change", render);
  const resize = new ResizeObserver(render);
  resize.observe(canvas);
  const disposables = [];
  current = {
    stop() {
      stopped = true;
      resize.disconnect();
      controls.dispose();
      for (const d of disposables) d.dispose();
      env.dispose();
      renderer.dispose();
    },
  };
  const mine = current;
  canvas.dataset.state = "loading";
  try {
    // The export's image URIs are relative to the asset ("../../textures/..."): GLTFLoader
    // resolves them against the asset's folder by itself.
    const loader = new GLTFLoader().setRequestHeader(authHeaders());
    const base = materialPath(project, name);
    const [sphereGltf, cushionGltf, sphereRes, cushionRes] = await Promise.all([
      loader.loadAsync(`${base}/gltf?patch=${patchParam(SPHERE_PATCH)}`),
      loader.loadAsync(`${base}/gltf?patch=${patchParam(CUSHION_PATCH)}`),
      getJson(`${base}/resolved?patch=${patchParam(SPHERE_PATCH)}`),
      getJson(`${base}/resolved?patch=${patchParam(CUSHION_PATCH)}`),
    ]);
    if (mine !== current) return;
    const sphere = sphereGltf.scene;
    sphere.scale.setScalar(SPHERE_RADIUS);
    sphere.position.set(0, CUSHION.h / 2 + SPHERE_RADIUS * 0.92, 0);
    scene.add(sphere);
    const cushionMaterial = firstMesh(cushionGltf.scene).material;
    const cushion = new THREE.Mesh(cushionGeometry(), cushionMaterial);
    scene.add(cushion);
    disposables.push(cushion.geometry);
    const checks = [
      checkScale(firstMesh(sphere).material, sphereRes.resolved, "sphere"),
      checkScale(cushionMaterial, cushionRes.resolved, "cushion"),
    ].filter(Boolean);
    const m = firstMesh(sphere).material;
    const has = [m.map && "base colour", m.normalMap && "normals", m.roughnessMap && "roughness",
      m.metalnessMap && "metallic-roughness", m.sheen > 0 && "sheen", m.alphaMap && "alpha"].filter(Boolean);
    const warnings = sphereGltf.asset?.extras?.warnings || [];
    caption.textContent = `glTF export on a ${fmtNum(2 * SPHERE_RADIUS)} m sphere and a ${fmtNum(CUSHION.w)} m cushion: ${has.join(", ") || "colour only"}. ` +
      checks.map((c) => `${c.label}: texture repeats ${fmtNum(c.got[0])} × ${fmtNum(c.got[1])} (${c.source})`).join("; ") +
      (warnings.length ? `. glTF warnings: ${warnings.map((w) => w.detail || w.message || w).join("; ")}` : "");
    canvas.dataset.maps = has.join(",");
    await renderer.compileAsync(scene, camera); // without blocking the page where it is slow
    if (mine !== current) return;
    render();
    canvas.dataset.state = checks.every((c) => c.ok) ? "ready" : "mismatch";
  } catch (err) {
    if (mine !== current) return;
    canvas.dataset.state = "error";
    caption.textContent = `The preview failed: ${err.message || err}`;
    caption.classList.add("error");
  }
}
