// The catalog's only way to the server: idmatd's public REST API (openapi.yaml), with the
// visitor's token, when one was given, from session storage (never in a URL).
const TOKEN_KEY = "idmatd.token";

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(value) {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
}

export function authHeaders() {
  const t = token();
  return t ? { Authorization: `Bearer ${t}` } : {};
}

// An answer that is not 2xx, with the problem (RFC 9457) the server gave.
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem?.detail || problem?.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

async function problemOf(res) {
  try {
    return await res.json();
  } catch {
    return null;
  }
}

export async function getJson(path) {
  const res = await fetch(path, { headers: { Accept: "application/json", ...authHeaders() } });
  if (!res.ok) throw new ApiError(res.status, await problemOf(res));
  return res.json();
}

export const enc = encodeURIComponent;
export const projectPath = (p) => `/v1/projects/${enc(p)}`;
export const materialPath = (p, m) => `${projectPath(p)}/materials/${enc(m)}`;
export const texturePath = (p, t) => `${projectPath(p)}/textures/${enc(t)}`;

// Shows the image at url in img: directly when anonymous; with a token, fetched with it (a
// private project's images need it) and shown from a blob, once the image comes into view.
const blobObserver =
  typeof IntersectionObserver === "function"
    ? new IntersectionObserver((entries) => {
        for (const e of entries) {
          if (!e.isIntersecting) continue;
          blobObserver.unobserve(e.target);
          loadBlob(e.target);
        }
      })
    : null;

async function loadBlob(img) {
  try {
    const res = await fetch(img.dataset.src, { headers: authHeaders() });
    if (!res.ok) throw new ApiError(res.status, null);
    const url = URL.createObjectURL(await res.blob());
    img.addEventListener("load", () => URL.revokeObjectURL(url), { once: true });
    img.src = url;
  } catch {
    img.alt = `${img.alt} (not available)`;
  }
}

export function showImage(img, url) {
  img.loading = "lazy";
  img.decoding = "async";
  if (!token()) {
    img.src = url;
    return;
  }
  img.dataset.src = url;
  if (blobObserver) blobObserver.observe(img);
  else loadBlob(img);
}

// PUT body to path with upload progress (fetch has none): resolves to {status, json}.
export function putWithProgress(path, body, contentType, onProgress) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open("PUT", path);
    xhr.setRequestHeader("Content-Type", contentType || "application/octet-stream");
    for (const [k, v] of Object.entries(authHeaders())) xhr.setRequestHeader(k, v);
    xhr.upload.onprogress = (e) => onProgress(e.loaded, e.lengthComputable ? e.total : body.size);
    xhr.onload = () => {
      let json = null;
      try {
        json = JSON.parse(xhr.responseText);
      } catch {
        /* not JSON */
      }
      resolve({ status: xhr.status, json, location: xhr.getResponseHeader("Location") });
    };
    xhr.onerror = () => reject(new Error("the upload failed: no answer from the server"));
    xhr.send(body);
  });
}
