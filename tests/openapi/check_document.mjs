// Usage: node check_document.mjs OPENAPI.json API.md BASE_URL
// 1. Every JSON example of docs/api.md is marked `<!-- schema: Name -->` and validates against
//    #/components/schemas/Name of the served document.
//    The example scenes of the repository (scenes/*.json) validate against #/components/schemas/Scene.
// 2. Live answers of the server validate against the schema of the response the document gives for
//    their (path, method, status); an undocumented status is an error.
import { createRequire } from "node:module";
import { readFileSync, readdirSync } from "node:fs";
import { dirname, join } from "node:path";
import assert from "node:assert/strict";

const require = createRequire(process.env.NODE_PATH + "/");
const Ajv2020 = require("ajv/dist/2020").default;
const addFormats = require("ajv-formats").default;
const [docPath, apiMd, base] = process.argv.slice(2);
const doc = JSON.parse(readFileSync(docPath, "utf8"));

// The whole document is one schema resource, so its "#/components/..." references resolve as they are.
// strict: false because OpenAPI adds keywords (discriminator, x-*) that are not JSON Schema's.
const ajv = new Ajv2020({ strict: false, allErrors: true });
addFormats(ajv);
ajv.addSchema(doc, "lucent");
const validator = (pointer) => {
  const v = ajv.getSchema("lucent" + pointer);
  assert.ok(v, "no schema at " + pointer);
  return v;
};
let failures = 0, checks = 0;
function check(what, pointer, value) {
  checks++;
  const v = validator(pointer);
  if (!v(value)) {
    failures++;
    console.error(`FAIL ${what} against ${pointer}:\n  ${ajv.errorsText(v.errors, { separator: "\n  " })}\n  value: ${JSON.stringify(value).slice(0, 400)}`);
  }
}

// --- 1. docs/api.md ------------------------------------------------------------------------------
const md = readFileSync(apiMd, "utf8");
const block = /(?:<!--\s*schema:\s*([A-Za-z0-9]+)\s*-->\s*\n)?```json\n([\s\S]*?)```/g;
let examples = 0;
for (const m of md.matchAll(block)) {
  const line = md.slice(0, m.index).split("\n").length;
  if (!m[1]) { failures++; console.error(`FAIL docs/api.md:${line}: a json example without <!-- schema: Name -->`); continue; }
  let value;
  try { value = JSON.parse(m[2]); } catch (e) { failures++; console.error(`FAIL docs/api.md:${line}: not JSON: ${e.message}`); continue; }
  check(`docs/api.md:${line}`, "#/components/schemas/" + m[1], value);
  examples++;
}
assert.ok(examples >= 6, `only ${examples} schema-marked examples in docs/api.md`);
const scenesDir = join(dirname(dirname(apiMd)), "scenes");
const sceneFiles = readdirSync(scenesDir).filter((f) => f.endsWith(".json"));
assert.ok(sceneFiles.length >= 3, "no example scenes in " + scenesDir);
for (const f of sceneFiles) check("scenes/" + f, "#/components/schemas/Scene", JSON.parse(readFileSync(join(scenesDir, f), "utf8")));

// --- 2. live answers -----------------------------------------------------------------------------
function responseSchema(tmpl, method, status, type) {
  const op = doc.paths[tmpl]?.[method.toLowerCase()];
  assert.ok(op, `${method} ${tmpl} is not documented`);
  let r = op.responses[String(status)];
  if (!r) return null;
  if (r.$ref) r = r.$ref.split("/").slice(1).reduce((o, k) => o[k], doc);
  if (!r.content) return "none";
  const key = Object.keys(r.content).find((k) => type.startsWith(k));
  return key ? r.content[key] : undefined;
}
async function call(method, path, tmpl, body) {
  const res = await fetch(base + path, {
    method, body, headers: body ? { "Content-Type": "application/json" } : {},
  });
  const type = res.headers.get("content-type") || "";
  const text = await res.text();
  const media = responseSchema(tmpl, method, res.status, type);
  const what = `${method} ${path} -> ${res.status}`;
  checks++;
  if (media === null) { failures++; console.error(`FAIL ${what}: status not documented`); }
  else if (media === undefined) { failures++; console.error(`FAIL ${what}: content type ${type} not documented`); }
  else if (media !== "none" && type.startsWith("application/json")) {
    const pointer = media.schema.$ref ? media.schema.$ref.slice(1) : null;
    const value = JSON.parse(text);
    if (pointer) check(what, "#" + pointer, value);
  }
  return { status: res.status, headers: res.headers, text, json: () => JSON.parse(text) };
}

const scene = {
  film: { width: 24, height: 16 },
  camera: { type: "perspective", position: [0, 1, 4], look_at: [0, 1, 0], up: [0, 1, 0], fov_y: 40 },
  render: { mode: "path", spp: 4, max_depth: 3, seed: 1 },
  materials: { white: { type: "diffuse", albedo: [0.8, 0.8, 0.8] }, lamp: { type: "diffuse", albedo: [0, 0, 0], emission: [5, 5, 5] } },
  shapes: [{ type: "sphere", center: [0, 1, 0], radius: 0.5, material: "white" },
           { type: "sphere", center: [0, 3, 0], radius: 0.5, material: "lamp" }],
  lights: [{ type: "point", position: [0, 3, 0], intensity: [5, 5, 5] }],
};
check("the live test scene", "#/components/schemas/Scene", scene);
check("a submission with priority", "#/components/schemas/JobSubmission", { ...scene, priority: 3 });

const ids = [];
for (let i = 0; i < 3; i++) {
  const r = await call("POST", "/v1/jobs", "/v1/jobs", JSON.stringify(scene));
  assert.equal(r.status, 202);
  ids.push(r.json().id);
}
const id = ids[2];
let state = "";
for (let i = 0; i < 1200 && state !== "done"; i++) {  // up to 2 min (ASan, loaded machine)
  const r = await call("GET", "/v1/jobs/" + id, "/v1/jobs/{id}");
  state = r.json().state;
  if (state !== "done") await new Promise((ok) => setTimeout(ok, 100));
}
assert.equal(state, "done");
// Paging: three jobs, two pages of two and one, newest first, the cursor in the Link header.
const p1 = await call("GET", "/v1/jobs?limit=2", "/v1/jobs");
assert.deepEqual(p1.json().map((j) => j.id), [ids[2], ids[1]]);
const link = p1.headers.get("link");
assert.match(link, /^<\/v1\/jobs\?limit=2&before=[0-9a-f]{16}>; rel="next"$/);
const p2 = await call("GET", link.slice(1, link.indexOf(">")), "/v1/jobs");
assert.deepEqual(p2.json().map((j) => j.id), [ids[0]]);
assert.equal(p2.headers.get("link"), null);
await call("GET", "/v1/jobs/" + id + "/convergence", "/v1/jobs/{id}/convergence");
const sc = await call("GET", "/v1/jobs/" + id + "/scene", "/v1/jobs/{id}/scene");
assert.deepEqual(sc.json(), scene);
await call("GET", "/v1/jobs/" + id + "/thumbnail?size=16", "/v1/jobs/{id}/thumbnail");
await call("GET", "/v1/jobs/" + id + "/image?format=exr", "/v1/jobs/{id}/image");
await call("POST", "/v1/validate", "/v1/validate", JSON.stringify(scene));
await call("GET", "/healthz", "/healthz");
await call("GET", "/metrics", "/metrics");
await call("DELETE", "/v1/jobs/" + id, "/v1/jobs/{id}");
// Errors: each with a documented status and the envelope.
for (const [method, path, tmpl, body, status] of [
  ["POST", "/v1/jobs", "/v1/jobs", "{\"film\": ", 400],
  ["POST", "/v1/jobs", "/v1/jobs", JSON.stringify({ ...scene, film: { width: 0 } }), 422],
  ["POST", "/v1/jobs", "/v1/jobs", JSON.stringify({ ...scene, film: { width: 100000 } }), 413],
  ["POST", "/v1/jobs?priority=5000", "/v1/jobs", JSON.stringify(scene), 422],
  ["GET", "/v1/jobs?limit=0", "/v1/jobs", null, 400],
  ["GET", "/v1/jobs?before=0000000000000000", "/v1/jobs", null, 400],
  ["GET", "/v1/jobs/0000000000000000", "/v1/jobs/{id}", null, 404],
  ["GET", "/v1/jobs/0000000000000000/scene", "/v1/jobs/{id}/scene", null, 404],
  ["GET", "/v1/jobs/" + id + "/thumbnail?size=5", "/v1/jobs/{id}/thumbnail", null, 400],
  ["GET", "/v1/jobs/" + id + "/image?format=bmp", "/v1/jobs/{id}/image", null, 400],
]) {
  const r = await call(method, path, tmpl, body);
  assert.equal(r.status, status, `${method} ${path}: ${r.text}`);
}
// The event stream of a finished job: every event's data against its documented schema.
const events = doc.paths["/v1/jobs/{id}/events"].get.responses["200"].content["text/event-stream"]["x-sse-events"];
const sse = await (await fetch(base + "/v1/jobs/" + ids[0] + "/events")).text();
const seen = [];
for (const frame of sse.split("\n\n")) {
  const type = /^event: (.*)$/m.exec(frame)?.[1];
  const data = /^data: (.*)$/m.exec(frame)?.[1];
  if (!type) continue;
  seen.push(type);
  assert.ok(events[type], `undocumented event type ${type}`);
  check(`event ${type}`, events[type].$ref, JSON.parse(data));
}
assert.deepEqual([seen[0], seen[seen.length - 1]], ["progress", "done"]);

console.log(`check_document: ${examples} docs/api.md examples, ${sceneFiles.length} scenes, ${checks} checks, ${failures} failures`);
process.exit(failures ? 1 : 0);
