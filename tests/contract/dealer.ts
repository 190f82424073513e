// A dealer's program against idmatd, typed only by what openapi-typescript generates from
// openapi/openapi.yaml (imported as "idmatd-contract"). contract_typescript compiles it with
// tsc --strict --noEmit; it is never run. Each `Expect<Equal<...>>` fails to compile when the
// contract loses a type (a member typed unknown, never or any, an untyped array), so a
// contract that a client generator cannot use breaks the build. No casts: the only untyped
// value is what fetch's Response.json() gives, assigned once in call().
import type { components, paths } from "idmatd-contract";

type Equal<A, B> = (<G>() => G extends A ? 1 : 2) extends <G>() => G extends B ? 1 : 2 ? true : false;
type Expect<T extends true> = T;

type Schemas = components["schemas"];
type Json<T> = T extends { content: { "application/json": infer B } } ? B : never;

type ListMaterials = paths["/v1/projects/{project}/materials"]["get"];
type MaterialPage = Json<ListMaterials["responses"][200]>;
type GetMaterial = paths["/v1/projects/{project}/materials/{name}"]["get"];
type MaterialEnvelope = Json<GetMaterial["responses"][200]>;
type PutMaterial = paths["/v1/projects/{project}/materials/{name}"]["put"];
type MaterialDocument = PutMaterial["requestBody"]["content"]["application/json"];
type PatchMaterial = paths["/v1/projects/{project}/materials/{name}"]["patch"];
type MaterialPatch = PatchMaterial["requestBody"]["content"]["application/merge-patch+json"];
type ListImages = paths["/v1/projects/{project}/textures/{name}/images"]["get"];
type ImagePage = Json<ListImages["responses"][200]>;
type CreateProject = paths["/v1/projects"]["post"];
type ProjectCreate = CreateProject["requestBody"]["content"]["application/json"];
type Project = Json<CreateProject["responses"][201]>;
type PutIndex = paths["/v1/projects/{project}/index"]["put"];
type MaterialIndex = PutIndex["requestBody"]["content"]["application/json"];
type IndexResult = Json<PutIndex["responses"][200]>;
type GetIndex = paths["/v1/projects/{project}/index"]["get"];
type Problem = Schemas["Problem"];

const base = "http://127.0.0.1:8080";

interface Answer<T> {
  status: number;
  etag: string | null;
  requestId: string | null;
  body: T;
}

// One request; the caller names the type its operation answers.
async function call<T>(method: string, path: string, token: string | null, body?: object,
                       contentType = "application/json"): Promise<Answer<T>> {
  const headers: Record<string, string> = {};
  if (token !== null) headers["Authorization"] = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = contentType;
  const response = await fetch(base + path, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const data: T = await response.json();
  return {
    status: response.status,
    etag: response.headers.get("ETag"),
    requestId: response.headers.get("X-Request-Id"),
    body: data,
  };
}

// 1. List materials; read items[i].name and document.Diffuse.Red.
export async function materialNames(project: string): Promise<string[]> {
  const names: string[] = [];
  let next: string | null = `/v1/projects/${project}/materials?limit=100`;
  while (next !== null) {
    const page: Answer<MaterialPage> = await call<MaterialPage>("GET", next, null);
    for (let i = 0; i < page.body.items.length; i++) {
      const name = page.body.items[i].name;
      const red = page.body.items[i].document.Diffuse?.Red;
      type _name = Expect<Equal<typeof name, string>>;
      type _red = Expect<Equal<typeof red, number | undefined>>;
      names.push(red === undefined ? name : `${name} (red ${red.toFixed(2)})`);
    }
    next = page.body.next;
  }
  return names;
}

// The resolved view: the metamaterial's members merged in, typed like a material.
export async function resolvedShininess(project: string, name: string): Promise<number | undefined> {
  const path = `/v1/projects/${project}/materials/${name}?resolved=true`;
  const answer = await call<MaterialEnvelope>("GET", path, null);
  type _resolved = Expect<Equal<GetMaterial["parameters"]["query"], { resolved?: "true" | "false" | "1" | "0" } | undefined>>;
  const taxonomy = answer.body.resolved?.Taxonomy?.mat;
  type _mat = Expect<Equal<typeof taxonomy, Schemas["Taxonomy"]["mat"] | undefined>>;
  return answer.body.resolved?.Shininess;
}

// 2. A merge patch: set one member, remove another.
export async function dimSpecular(project: string, name: string, token: string): Promise<number> {
  const patch: MaterialPatch = { Shininess: 16, Specular: null };
  type _open = Expect<Equal<MaterialPatch[string], unknown>>; // open: any member of the kind
  const answer = await call<MaterialEnvelope>("PATCH", `/v1/projects/${project}/materials/${name}`,
                                              token, patch, "application/merge-patch+json");
  return answer.body.revision;
}

// 3. A material with Extensions and an inline mapping.
export async function putOak(project: string, token: string): Promise<string | null> {
  const oak: MaterialDocument = {
    Diffuse: { Red: 0.5, Green: 0.35, Blue: 0.2 },
    DiffuseMap: "OakGrain",
    Mapping: { ScaleS: 2, ScaleT: 2, Rotation: 90 },
    Extensions: { "com.dealer": { sku: "OAK-1", tags: ["wood", "natural"] } },
  };
  type _ext = Expect<Equal<NonNullable<MaterialDocument["Extensions"]>[string], unknown>>;
  const answer = await call<MaterialEnvelope>("PUT", `/v1/projects/${project}/materials/Oak`, token, oak);
  const mapping = answer.body.document.Mapping;
  if (typeof mapping === "object") {
    const scale = mapping.ScaleS;
    type _scale = Expect<Equal<typeof scale, number | undefined>>;
  }
  return answer.etag;
}

// 4. An image list's widths.
export async function imageWidths(project: string, texture: string): Promise<number[]> {
  const answer = await call<ImagePage>("GET", `/v1/projects/${project}/textures/${texture}/images`, null);
  const widths = answer.body.items.map((image) => image.width);
  type _widths = Expect<Equal<typeof widths, number[]>>;
  type _map = Expect<Equal<ImagePage["items"][number]["map"], Schemas["Image"]["map"]>>;
  return widths;
}

// 5. A project created with only its Name.
export async function createProject(token: string): Promise<Project> {
  const project: ProjectCreate = { Name: "Demo" };
  const answer = await call<Project>("POST", "/v1/projects", token, project);
  type _title = Expect<Equal<Project["Title"], string>>;
  return answer.body;
}

// 6. An index PUT, and the index read back.
export async function replaceIndex(project: string, token: string): Promise<number> {
  const index: MaterialIndex = {
    Version: "1.2",
    Project: project,
    Materials: [{ Name: "Oak", Diffuse: { Red: 0.5, Green: 0.35, Blue: 0.2 }, Metamaterial: "Wood" }],
    Metamaterials: [{ Name: "Wood", Taxonomy: { mat: "oak" } }],
    Mappings: [{ Name: "Plank", ScaleS: 2 }],
    Textures: [{ Name: "OakGrain", Mapping: "Plank" }],
    Extensions: { "com.dealer": { imported: true } },
  };
  const answer = await call<IndexResult | Problem>("PUT", `/v1/projects/${project}/index`, token, index);
  const read = await call<Json<GetIndex["responses"][200]>>("GET", `/v1/projects/${project}/index`, token);
  const first = read.body.Materials?.[0]?.Name;
  type _first = Expect<Equal<typeof first, string | undefined>>;
  type _index = Expect<Equal<Json<GetIndex["responses"][200]>, Schemas["MaterialIndex"]>>;
  return "revision" in answer.body ? answer.body.revision : -1;
}

// Every answer carries X-Request-Id; the contract says so (required: true).
type _rid = Expect<Equal<ListMaterials["responses"][200]["headers"]["X-Request-Id"], string>>;
type _etag = Expect<Equal<GetMaterial["responses"][200]["headers"]["ETag"], string>>;
