// Drops files on the web page in headless chromium, against a lucentd whose --assets folder is empty:
// a GLB alone (hashed in the page, uploaded, submitted with a scene the page makes: the image appears),
// the same GLB again (nothing uploaded), a scene .json with its .gltf, .bin and PNG dropped as loose
// files (found by name; the texture shows), the .gltf with its files and no scene (the page makes one;
// the same bytes under other names: nothing uploaded), and a scene without its files (the error names them). The
// page's fallback SHA-256 (for plain-HTTP pages, which get no crypto.subtle) equals Node's.
import { createRequire } from "node:module";
import assert from "node:assert/strict";
import crypto from "node:crypto";
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const require = createRequire(process.env.NODE_PATH + "/");
const { chromium } = require("playwright-core");
const [base, executablePath, profile, shot] = process.argv.slice(2);
const here = path.dirname(fileURLToPath(import.meta.url));
const glb = fs.readFileSync(path.join(here, "..", "data", "blender", "textured_quad.glb"));
const sha = (b) => crypto.createHash("sha256").update(b).digest("hex");

// The GLB as a .gltf + .bin + PNG (what a glTF user has on disk).
function splitGlb(bytes) {
  const jsonLength = bytes.readUInt32LE(12);
  const doc = JSON.parse(bytes.subarray(20, 20 + jsonLength).toString("utf8"));
  const binAt = 20 + jsonLength;
  const bin = bytes.subarray(binAt + 8, binAt + 8 + bytes.readUInt32LE(binAt));
  doc.buffers = [{ byteLength: bin.length, uri: "quad.bin" }];
  const view = doc.bufferViews[doc.images[0].bufferView];
  const png = bin.subarray(view.byteOffset || 0, (view.byteOffset || 0) + view.byteLength);
  delete doc.images[0].bufferView;
  delete doc.images[0].mimeType;
  doc.images[0].uri = "textures/image%200.png";
  return { gltf: Buffer.from(JSON.stringify(doc)), bin: Buffer.from(bin), png: Buffer.from(png) };
}

async function drop(page, files) {
  await page.evaluate(async (list) => {
    const dt = new DataTransfer();
    for (const f of list) {
      const bytes = Uint8Array.from(atob(f.b64), (c) => c.charCodeAt(0));
      dt.items.add(new File([bytes], f.name));
    }
    for (const type of ["dragenter", "dragover", "drop"])
      document.body.dispatchEvent(new DragEvent(type, { bubbles: true, cancelable: true, dataTransfer: dt }));
  }, files.map(([name, bytes]) => ({ name, b64: bytes.toString("base64") })));
}

async function metric(name) {
  const text = await (await fetch(base + "/metrics")).text();
  return text.split("\n").filter((l) => l.startsWith(name + " ") || l.startsWith(name + "{"))
    .reduce((s, l) => s + Number(l.split(" ").pop()), 0);
}

async function waitDone(page, previousJob) {
  await page.waitForFunction((prev) => { const id = new URL(location.href).searchParams.get("job");
    return id && id !== prev && document.getElementById("state").textContent === "done"; }, previousJob, { timeout: 60000 });
  await page.waitForFunction(() => { const i = document.getElementById("preview"); return i.complete && i.naturalWidth > 0; },
                             null, { timeout: 20000 });
  return new URL(page.url()).searchParams.get("job");
}

// Mean colour of a region of the preview image (fractions of its size), read through a canvas.
const region = (page, x0, y0, x1, y1) => page.evaluate(([a, b, c, d]) => {
  const img = document.getElementById("preview");
  const cv = document.createElement("canvas");
  cv.width = img.naturalWidth; cv.height = img.naturalHeight;
  const g = cv.getContext("2d");
  g.drawImage(img, 0, 0);
  const px = g.getImageData(Math.floor(a * cv.width), Math.floor(b * cv.height),
                            Math.max(1, Math.floor((c - a) * cv.width)), Math.max(1, Math.floor((d - b) * cv.height))).data;
  const m = [0, 0, 0];
  for (let i = 0; i < px.length; i += 4) for (let k = 0; k < 3; k++) m[k] += px[i + k];
  return m.map((v) => v / (px.length / 4));
}, [x0, y0, x1, y1]);

// The page uploads through the blob routes (issue 26): a lucentd without them fails the test.
const probe = await fetch(base + "/v1/blobs/missing", { method: "POST", headers: { "Content-Type": "application/json" },
                                                        body: '{"blobs": []}' });
if (probe.status === 404) {
  console.error("FAIL: this lucentd has no blob store (POST /v1/blobs/missing is 404 no such route)");
  process.exit(1);
}

const context = await chromium.launchPersistentContext(profile, {
  executablePath, headless: true,
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});
try {
  const page = await context.newPage();
  page.on("pageerror", (e) => { console.error("page error:", e); process.exitCode = 1; });
  await page.goto(base + "/");

  // The fallback digest, at the padding edges and on the GLB.
  for (const n of [0, 1, 55, 56, 63, 64, 65, 1000]) {
    const bytes = crypto.randomBytes(n);
    const got = await page.evaluate((b64) => window.lucentDrop.sha256Fallback(Uint8Array.from(atob(b64), (c) => c.charCodeAt(0))),
                                    bytes.toString("base64"));
    assert.equal(got, sha(bytes), `fallback SHA-256 of ${n} bytes`);
  }

  // A GLB alone: the image appears; its blob went up once.
  const received0 = await metric("lucent_blob_bytes_received_total");
  await drop(page, [["textured_quad.glb", glb]]);
  const job1 = await waitDone(page, null);
  const scene1 = JSON.parse(await page.inputValue("#scene"));
  assert.deepEqual(scene1.assets, { "textured_quad.glb": "sha256:" + sha(glb) });
  assert.deepEqual(scene1.shapes[0], { type: "gltf", file: "textured_quad.glb", material: "default" });
  assert.equal(scene1.camera.type, "perspective");  // the file has no camera: one that frames it
  assert.equal(await page.getAttribute("#dropinfo", "data-uploaded"), "1");
  assert.equal(await metric("lucent_blob_bytes_received_total") - received0, glb.length);
  assert.equal(await page.evaluate(() => document.getElementById("preview").naturalWidth), 640);
  const mid = await region(page, 0.45, 0.45, 0.55, 0.55);
  assert.ok(Math.max(...mid) > 40, `the model is in the middle of the image: ${mid}`);
  await page.screenshot({ path: shot, fullPage: true });

  // The same GLB again: nothing to upload.
  await drop(page, [["textured_quad.glb", glb]]);
  const job2 = await waitDone(page, job1);
  assert.equal(await page.getAttribute("#dropinfo", "data-uploaded"), "0");
  assert.match(await page.textContent("#dropinfo"), /all already on the server/);
  assert.equal(await metric("lucent_blob_bytes_received_total") - received0, glb.length);

  // A scene .json with its files, dropped loose: found by name, uploaded, the texture's quadrants show.
  const { gltf, bin, png } = splitGlb(glb);
  const scene = {
    film: { width: 32, height: 32 },
    camera: { type: "orthographic", position: [0, 3, 0], look_at: [0, 0, 0], up: [0, 0, -1], height: 2 },
    render: { spp: 4, max_depth: 1 },
    shapes: [{ type: "gltf", file: "models/quad.gltf" }],
    lights: [{ type: "environment", radiance: [1, 1, 1] }],
  };
  const sceneBytes = Buffer.from(JSON.stringify(scene));
  await drop(page, [["scene.json", sceneBytes], ["quad.gltf", gltf], ["quad.bin", bin], ["image 0.png", png]]);
  const job3 = await waitDone(page, job2);
  const scene3 = JSON.parse(await page.inputValue("#scene"));
  assert.deepEqual(scene3.assets, { "models/quad.gltf": "sha256:" + sha(gltf), "models/quad.bin": "sha256:" + sha(bin),
                                    "models/textures/image 0.png": "sha256:" + sha(png) });
  const topLeft = await region(page, 0.1, 0.1, 0.4, 0.4);
  assert.ok(topLeft[0] > 150 && topLeft[1] < 60 && topLeft[2] < 60, `the texture's red quadrant: ${topLeft}`);
  await page.screenshot({ path: shot.replace(/\.png$/, "-scene.png"), fullPage: true });

  // A .gltf with its files and no scene: the page makes the model's scene, the three files go up.
  await drop(page, [["quad.gltf", gltf], ["quad.bin", bin], ["image 0.png", png]]);
  const job4 = await waitDone(page, job3);
  const scene4 = JSON.parse(await page.inputValue("#scene"));
  assert.deepEqual(Object.keys(scene4.assets).sort(), ["quad.bin", "quad.gltf", "textures/image 0.png"]);
  assert.equal(scene4.shapes[0].file, "quad.gltf");
  // Other names, the same bytes as the scene's files: content-addressed, nothing to send.
  assert.equal(await page.getAttribute("#dropinfo", "data-uploaded"), "0");

  // The scene without its files: nothing is submitted, the error names what to drop.
  await drop(page, [["scene.json", sceneBytes]]);
  await page.waitForFunction(() => document.getElementById("error").textContent.includes("models/quad.gltf"), null,
                             { timeout: 30000 });
  assert.match(await page.textContent("#error"), /drop these files with the scene too/);
  assert.equal(new URL(page.url()).searchParams.get("job"), job4);
  console.log(`ok: dropped GLB -> job ${job1}, again -> ${job2} (no upload), scene + files -> ${job3}, ` +
              `.gltf + files -> ${job4}; screenshots ${shot}, -scene`);
} finally {
  await context.close();
}
