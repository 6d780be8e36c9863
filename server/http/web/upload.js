"use strict";
// Files dropped on the page (or picked with "Open files"): a .glb, a .gltf with its files, or a scene
// .json with its files. Every file the scene needs is found (its `file` fields, OBJ mtllib -> MTL
// texture maps, glTF buffers and images), hashed here (SHA-256), the server is asked which blobs it
// lacks (POST /v1/blobs/missing), only those are uploaded (PUT /v1/blobs/{sha256}), and the scene goes
// into the editor with its "assets" manifest and is submitted like any other. A model without a scene
// gets one made here: its own camera, else one framing its bounds; its own lights, else a sky and a sun
// (the scene POST /v1/jobs with a GLB body makes on the server). Inlined into index.html at build time
// (server/http/CMakeLists.txt); it uses the page's $, showError and submit.
(() => {
  const MODEL_FILM = { width: 640, height: 480 };
  const HINT = "or drop a .glb, a .gltf with its files, or a scene .json with its files on the page";
  const MODEL_EXT = /\.(glb|gltf)$/i;
  // The MTL statements whose texture Lucent's OBJ importer reads (docs/scene-format.md).
  const MTL_MAPS = new Set(["map_kd", "map_ks", "map_ke", "norm", "map_bump", "bump", "map_d"]);
  const MTL_OPTION_ARGS = { "-blendu": 1, "-blendv": 1, "-clamp": 1, "-boost": 1, "-bm": 1, "-imfchan": 1,
                            "-type": 1, "-colorspace": 1, "-texres": 1, "-cc": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3 };

  const style = document.createElement("style");
  style.textContent = `
    #dropzone { position: fixed; inset: 0; background: rgba(20, 40, 80, .82); border: 3px dashed #8ab4ff;
                display: flex; align-items: center; justify-content: center; font-size: 20px; z-index: 10;
                pointer-events: none; }
    #dropzone[hidden] { display: none; }
    #dropinfo { color: #8a8f98; }
    #dropinfo.busy { color: #c0c6ce; }`;
  document.head.append(style);

  class DropError extends Error {}
  const info = (text, busy) => { const el = $("dropinfo"); el.textContent = text || HINT; el.className = busy ? "busy" : ""; };
  const mib = (n) => (n / 1048576).toFixed(1) + " MiB";

  // ---- names ---------------------------------------------------------------------------------------
  function normalize(path) {
    const out = [];
    for (const part of path.replace(/\\/g, "/").split("/")) {
      if (part === "" || part === ".") continue;
      if (part === "..") { if (!out.length) return null; out.pop(); } else out.push(part);
    }
    return out.join("/");
  }
  const dirname = (p) => (p.includes("/") ? p.slice(0, p.lastIndexOf("/")) : "");
  const join = (dir, p) => (dir ? dir + "/" + p : p);
  const basename = (p) => p.slice(p.lastIndexOf("/") + 1);

  // The dropped files by path relative to the scene's folder; a name the scene uses is found by that
  // path, else by its file name alone when one dropped file has it (files dropped without their folders).
  class Files {
    constructor(list, root) {
      this.byPath = new Map();
      this.byBase = new Map();
      for (const { path, file } of list) {
        const rel = root && path.startsWith(root + "/") ? path.slice(root.length + 1) : path;
        this.byPath.set(rel, file);
        const b = basename(rel);
        this.byBase.set(b, this.byBase.has(b) ? null : file);
      }
    }
    find(name) { return this.byPath.get(name) || this.byBase.get(basename(name)) || null; }
  }

  async function collect(dataTransfer) {
    const out = [];
    const walk = async (entry, prefix) => {
      if (entry.isFile) {
        out.push({ path: prefix + entry.name, file: await new Promise((ok, fail) => entry.file(ok, fail)) });
      } else if (entry.isDirectory) {
        const reader = entry.createReader();
        for (;;) {
          const batch = await new Promise((ok, fail) => reader.readEntries(ok, fail));
          if (!batch.length) break;
          for (const e of batch) await walk(e, prefix + entry.name + "/");
        }
      }
    };
    const entries = [...(dataTransfer.items || [])].filter((i) => i.kind === "file")
      .map((i) => (i.webkitGetAsEntry ? i.webkitGetAsEntry() : null));
    if (entries.length && entries.every(Boolean)) {
      for (const e of entries) await walk(e, "");
    } else {
      for (const f of dataTransfer.files) out.push({ path: f.webkitRelativePath || f.name, file: f });
    }
    return out;
  }

  // ---- what each file references ---------------------------------------------------------------------
  async function glbJson(file) {
    const head = new DataView(await file.slice(0, 20).arrayBuffer());
    if (head.byteLength < 20 || head.getUint32(0, true) !== 0x46546c67 || head.getUint32(4, true) !== 2 ||
        head.getUint32(16, true) !== 0x4e4f534a)
      throw new DropError(file.name + " is not a binary glTF 2.0 file");
    const n = head.getUint32(12, true);
    return JSON.parse(new TextDecoder().decode(await file.slice(20, 20 + n).arrayBuffer()));
  }

  async function gltfJson(name, file) {
    try {
      return /\.glb$/i.test(name) ? await glbJson(file) : JSON.parse(await file.text());
    } catch (e) {
      if (e instanceof DropError) throw e;
      throw new DropError(name + " is not a glTF document: " + e.message);
    }
  }

  async function references(name, file) {
    const refs = [];  // [name, where]
    if (/\.obj$/i.test(name)) {
      for (const line of (await file.text()).split(/\r?\n/)) {
        const m = /^\s*mtllib\s+(.+)$/.exec(line);
        if (m) for (const lib of m[1].trim().split(/\s+/)) refs.push([join(dirname(name), lib), name + ": mtllib", "mtl", dirname(name)]);
      }
    } else if (MODEL_EXT.test(name)) {
      const doc = await gltfJson(name, file);
      for (const section of ["buffers", "images"])
        (doc[section] || []).forEach((entry, i) => {
          const uri = entry && entry.uri;
          if (typeof uri !== "string" || !uri || uri.startsWith("data:")) return;
          if (/^[a-z][a-z0-9+.-]*:/i.test(uri))
            throw new DropError(name + ": /" + section + "/" + i + "/uri '" + uri + "': only data: URIs and files beside the model can be sent");
          refs.push([join(dirname(name), decodeURIComponent(uri)), name + ": /" + section + "/" + i + "/uri"]);
        });
    }
    return refs;
  }

  async function mtlTextures(name, file, objFolder) {
    const refs = [];
    (await file.text()).split(/\r?\n/).forEach((line, n) => {
      const t = line.trim().split(/\s+/);
      if (!t.length || !MTL_MAPS.has(t[0].toLowerCase())) return;
      let tex = null;
      for (let i = 1; i < t.length;) {
        const args = MTL_OPTION_ARGS[t[i]];
        if (args === undefined) { tex = t[i++]; continue; }
        i++;
        if (args === 3) { for (let k = 0; k < 3 && i < t.length && /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(t[i]); k++) i++; }
        else i += args;
      }
      if (tex) refs.push([join(objFolder, tex), name + ":" + (n + 1) + ": " + t[0]]);
    });
    return refs;
  }

  // Every file of the scene: {manifest name: File}. The scene's own names are checked like the server
  // checks them; a file that was not dropped is an error naming it and who needs it.
  async function sceneFiles(scene, files) {
    const want = [];
    const fields = (v, ptr) => {
      if (Array.isArray(v)) v.forEach((x, i) => fields(x, ptr + "/" + i));
      else if (v && typeof v === "object")
        for (const [k, x] of Object.entries(v)) {
          if (ptr === "" && k === "assets") continue;
          const here = ptr + "/" + k.replace(/~/g, "~0").replace(/\//g, "~1");
          if (k === "file" && typeof x === "string") want.push([x, here]); else fields(x, here);
        }
    };
    fields(scene, "");
    const given = scene.assets && typeof scene.assets === "object" ? scene.assets : {};
    const found = new Map();
    const missing = [];
    while (want.length) {
      const [raw, where, kind, objFolder] = want.shift();
      const name = normalize(raw);
      if (name === null || /^([a-z]:)?[\\/]/i.test(raw) || /^[a-z]:/i.test(raw))
        throw new DropError(where + ": '" + raw + "' is not a path inside the scene's folder");
      if (found.has(name) || name in given || raw in given) continue;
      const file = files.find(name);
      if (!file) { missing.push(name + " (" + where + ")"); continue; }
      found.set(name, file);
      if (raw !== name && !raw.split("/").includes("..")) found.set(raw, file);  // the scene's own spelling too
      if (kind === "mtl") want.push(...await mtlTextures(name, file, objFolder));
      else want.push(...await references(name, file));
    }
    if (missing.length)
      throw new DropError("drop these files with the scene too (or its whole folder): " + missing.join(", "));
    return found;
  }

  // ---- a scene for a model alone -----------------------------------------------------------------------
  function mat4(node) {
    if (Array.isArray(node.matrix) && node.matrix.length === 16) return node.matrix.slice();  // column-major
    const [x, y, z, w] = node.rotation || [0, 0, 0, 1], [sx, sy, sz] = node.scale || [1, 1, 1];
    const [tx, ty, tz] = node.translation || [0, 0, 0];
    return [(1 - 2 * (y * y + z * z)) * sx, 2 * (x * y + z * w) * sx, 2 * (x * z - y * w) * sx, 0,
            2 * (x * y - z * w) * sy, (1 - 2 * (x * x + z * z)) * sy, 2 * (y * z + x * w) * sy, 0,
            2 * (x * z + y * w) * sz, 2 * (y * z - x * w) * sz, (1 - 2 * (x * x + y * y)) * sz, 0, tx, ty, tz, 1];
  }
  const mul = (a, b) => { const r = new Array(16).fill(0);
    for (let c = 0; c < 4; c++) for (let i = 0; i < 4; i++) for (let k = 0; k < 4; k++) r[c * 4 + i] += a[k * 4 + i] * b[c * 4 + k];
    return r; };

  // Depth-first over the default scene (as the importer walks it): the first camera a node places, the
  // world bounds of the POSITION accessors (glTF requires their min and max), whether any light is placed.
  function survey(doc) {
    const nodes = doc.nodes || [];
    const out = { camera: null, lo: [Infinity, Infinity, Infinity], hi: [-Infinity, -Infinity, -Infinity], lights: false };
    const visit = (index, parent, depth) => {
      const node = nodes[index];
      if (!node || depth > 64) return;
      const m = mul(parent, mat4(node));
      if (out.camera === null && Number.isInteger(node.camera)) out.camera = node.camera;
      if (node.extensions && node.extensions.KHR_lights_punctual) out.lights = true;
      const mesh = doc.meshes && doc.meshes[node.mesh];
      for (const prim of (mesh && mesh.primitives) || []) {
        const acc = doc.accessors && doc.accessors[prim.attributes && prim.attributes.POSITION];
        if (!acc || !acc.min || !acc.max) continue;
        for (let c = 0; c < 8; c++) {
          const p = [c & 1 ? acc.max[0] : acc.min[0], c & 2 ? acc.max[1] : acc.min[1], c & 4 ? acc.max[2] : acc.min[2]];
          for (let i = 0; i < 3; i++) {
            const v = m[i] * p[0] + m[4 + i] * p[1] + m[8 + i] * p[2] + m[12 + i];
            out.lo[i] = Math.min(out.lo[i], v);
            out.hi[i] = Math.max(out.hi[i], v);
          }
        }
      }
      for (const child of node.children || []) visit(child, m, depth + 1);
    };
    const scenes = doc.scenes || [];
    const scene = scenes[Number.isInteger(doc.scene) ? doc.scene : 0];
    const roots = scene ? scene.nodes || [] : nodes.map((_, i) => i);
    const identity = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
    for (const r of roots) visit(r, identity, 0);
    return out;
  }

  function modelScene(name, doc) {
    const s = survey(doc);
    const scene = { film: { ...MODEL_FILM } };
    if (s.camera !== null) {
      scene.camera = { type: "gltf", shape: 0, camera: s.camera };
    } else {
      // From the front (+Z), a little right and above, where the bounding sphere fills the narrower
      // field of view (the server's framing for a GLB alone).
      const ok = s.lo.every(isFinite);
      const lo = ok ? s.lo : [-1, -1, -1], hi = ok ? s.hi : [1, 1, 1];
      const center = lo.map((v, i) => (v + hi[i]) / 2);
      const radius = Math.hypot(...hi.map((v, i) => v - lo[i])) / 2 || 1;
      const halfV = (40 * Math.PI / 180) / 2, halfH = Math.atan(Math.tan(halfV) * MODEL_FILM.width / MODEL_FILM.height);
      const dist = 1.05 * radius / Math.sin(Math.min(halfV, halfH));
      const from = [0.55, 0.4, 1.0], len = Math.hypot(...from);
      scene.camera = { type: "perspective", position: center.map((c, i) => c + dist * from[i] / len), look_at: center,
                       up: [0, 1, 0], fov_y: 40 };
    }
    scene.materials = { default: { type: "diffuse", albedo: [0.8, 0.8, 0.8] } };
    scene.shapes = [{ type: "gltf", file: name, material: "default" }];
    const t = [0.4, 1.0, 0.6], tl = Math.hypot(...t);
    scene.lights = s.lights ? [] : [{ type: "environment", radiance: [0.25, 0.25, 0.25] },
                                    { type: "directional", direction: t.map((v) => -v / tl), irradiance: [2.5, 2.5, 2.5] }];
    return scene;
  }

  // ---- hashing and uploads ------------------------------------------------------------------------------
  // SHA-256 (FIPS 180-4) for pages served over plain HTTP from another host, where browsers offer no
  // crypto.subtle (it exists only in secure contexts: https, localhost). The server verifies every blob.
  const K = new Uint32Array([
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5, 0xd807aa98,
    0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786,
    0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8,
    0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13,
    0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819,
    0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a,
    0x5b9cca4f, 0x682e6ff3, 0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
    0xc67178f2]);
  function sha256Fallback(bytes) {
    const n = bytes.length, total = Math.ceil((n + 9) / 64) * 64;
    const msg = new Uint8Array(total);
    msg.set(bytes);
    msg[n] = 0x80;
    const dv = new DataView(msg.buffer);
    dv.setUint32(total - 8, Math.floor(n / 0x20000000));
    dv.setUint32(total - 4, (n << 3) >>> 0);
    const h = new Uint32Array([0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19]);
    const w = new Uint32Array(64);
    const rotr = (x, r) => (x >>> r) | (x << (32 - r));
    for (let off = 0; off < total; off += 64) {
      for (let i = 0; i < 16; i++) w[i] = dv.getUint32(off + 4 * i);
      for (let i = 16; i < 64; i++) {
        const a = w[i - 15], b = w[i - 2];
        w[i] = w[i - 16] + (rotr(a, 7) ^ rotr(a, 18) ^ (a >>> 3)) + w[i - 7] + (rotr(b, 17) ^ rotr(b, 19) ^ (b >>> 10));
      }
      let [a, b, c, d, e, f, g, k] = h;
      for (let i = 0; i < 64; i++) {
        const t1 = (k + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + K[i] + w[i]) >>> 0;
        const t2 = ((rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c))) >>> 0;
        k = g; g = f; f = e; e = (d + t1) >>> 0; d = c; c = b; b = a; a = (t1 + t2) >>> 0;
      }
      h[0] += a; h[1] += b; h[2] += c; h[3] += d; h[4] += e; h[5] += f; h[6] += g; h[7] += k;
    }
    return [...h].map((x) => x.toString(16).padStart(8, "0")).join("");
  }

  async function sha256(file) {
    const bytes = await file.arrayBuffer();
    if (!(window.crypto && crypto.subtle)) return sha256Fallback(new Uint8Array(bytes));
    const d = new Uint8Array(await crypto.subtle.digest("SHA-256", bytes));
    return [...d].map((x) => x.toString(16).padStart(2, "0")).join("");
  }

  async function api(method, url, body) {
    const r = await fetch(url, { method, headers: Object.assign({ "Content-Type": "application/json" }, authHeaders()),
                                 body: JSON.stringify(body) });
    const doc = await r.json().catch(() => null);
    if (!r.ok) throw Object.assign(new Error("request failed"), { env: doc, status: r.status });
    return doc;
  }

  // XMLHttpRequest, not fetch: it reports upload progress.
  function put(digest, file, onProgress) {
    return new Promise((resolve, reject) => {
      const x = new XMLHttpRequest();
      x.open("PUT", "/v1/blobs/" + digest);
      for (const [k, v] of Object.entries(authHeaders())) x.setRequestHeader(k, v);
      x.upload.onprogress = (e) => onProgress(e.loaded);
      x.onload = () => {
        if (x.status === 200 || x.status === 201) { resolve(x.status); return; }
        let env = null;
        try { env = JSON.parse(x.responseText); } catch (e) { /* not JSON */ }
        reject(Object.assign(new Error("upload failed"), { env, status: x.status }));
      };
      x.onerror = () => reject(Object.assign(new Error("upload failed"), { env: { error: { code: "network", message: "the upload of " + file.name + " failed" } } }));
      x.send(file);
    });
  }

  // Hashes the files, uploads the blobs the server lacks; returns the "assets" manifest and what was sent.
  async function upload(found) {
    const names = [...found.keys()];
    const digests = new Map();  // File -> hex, a file listed under two names is hashed once
    let hashed = 0;
    for (const file of new Set(found.values())) {
      info("hashing " + (++hashed) + " of " + new Set(found.values()).size + ": " + file.name, true);
      digests.set(file, await sha256(file));
    }
    const byDigest = new Map([...digests].map(([file, d]) => [d, file]));
    const { missing } = await api("POST", "/v1/blobs/missing", { blobs: [...byDigest.keys()] });
    const total = missing.reduce((s, d) => s + byDigest.get(d).size, 0);
    let done = 0;
    for (const [i, d] of missing.entries()) {
      const file = byDigest.get(d);
      await put(d, file, (loaded) => info("uploading " + (i + 1) + " of " + missing.length + " (" + file.name + "): " +
                                          mib(done + loaded) + " / " + mib(total), true));
      done += file.size;
    }
    const assets = {};
    for (const n of names) assets[n] = "sha256:" + digests.get(found.get(n));
    return { assets, sent: missing.length, bytes: total, files: byDigest.size };
  }

  // ---- a drop, start to end -------------------------------------------------------------------------------
  async function handle(list) {
    showError(null);
    if (!list.length) return;
    const jsons = list.filter((f) => /\.json$/i.test(f.path));
    const models = list.filter((f) => MODEL_EXT.test(f.path));
    const depth = (p) => p.split("/").length;
    let scene, files, label;
    if (jsons.length) {
      const top = Math.min(...jsons.map((f) => depth(f.path)));
      const mains = jsons.filter((f) => depth(f.path) === top);
      if (mains.length > 1) throw new DropError("drop one scene .json at a time (got " + mains.map((f) => f.path).join(", ") + ")");
      try { scene = JSON.parse(await mains[0].file.text()); } catch (e) { throw new DropError(mains[0].path + " is not JSON: " + e.message); }
      if (!scene || typeof scene !== "object" || Array.isArray(scene)) throw new DropError(mains[0].path + " is not a scene document");
      files = new Files(list, dirname(mains[0].path));
      label = mains[0].path;
    } else if (models.length) {
      const top = Math.min(...models.map((f) => depth(f.path)));
      const mains = models.filter((f) => depth(f.path) === top);
      if (mains.length > 1) throw new DropError("drop one model at a time, with its files (got " + mains.map((f) => f.path).join(", ") + ")");
      const name = basename(mains[0].path);
      files = new Files(list, dirname(mains[0].path));
      scene = modelScene(name, await gltfJson(name, mains[0].file));
      label = mains[0].path;
    } else {
      throw new DropError("drop a .glb, a .gltf with its files, or a scene .json with its files");
    }
    const found = await sceneFiles(scene, files);
    const sent = await upload(found);
    if (Object.keys(sent.assets).length) scene.assets = Object.assign({}, scene.assets || {}, sent.assets);
    info(label + ": " + sent.files + " file(s), " + (sent.sent ? sent.sent + " uploaded (" + mib(sent.bytes) + ")" : "all already on the server"));
    $("dropinfo").dataset.uploaded = sent.sent;
    // Into the editor, and submitted from there: errors are marked on its lines as for typed scenes.
    $("scene").value = JSON.stringify(scene, null, 2);
    delete $("scene").dataset.job;
    const sel = $("example");
    let opt = sel.querySelector("option[data-drop]");
    if (!opt) { opt = document.createElement("option"); opt.dataset.drop = ""; opt.disabled = true; sel.prepend(opt); }
    opt.textContent = "dropped: " + label;
    opt.value = "";
    sel.value = "";
    await submit();
  }

  async function run(list) {
    try {
      await handle(list);
    } catch (e) {
      info("");
      if (e instanceof DropError) showError({ error: { code: "drop", message: e.message } });
      else if (e.env || e.status) showError(e.env || { error: { code: "error", message: e.message } }, e.status);
      else showError({ error: { code: "error", message: String(e && e.message || e) } });
    }
  }

  // ---- wiring ---------------------------------------------------------------------------------------------
  const zone = document.createElement("div");
  zone.id = "dropzone";
  zone.hidden = true;
  zone.textContent = "Drop a .glb, a .gltf with its files, or a scene .json with its files";
  info("");
  document.body.append(zone);
  let depthCount = 0;
  const hasFiles = (e) => e.dataTransfer && [...(e.dataTransfer.types || [])].includes("Files");
  window.addEventListener("dragenter", (e) => { if (hasFiles(e)) { depthCount++; zone.hidden = false; e.preventDefault(); } });
  window.addEventListener("dragleave", () => { if (--depthCount <= 0) { depthCount = 0; zone.hidden = true; } });
  window.addEventListener("dragover", (e) => { if (hasFiles(e)) e.preventDefault(); });
  window.addEventListener("drop", async (e) => {
    if (!hasFiles(e)) return;
    e.preventDefault();
    depthCount = 0;
    zone.hidden = true;
    info("reading the dropped files", true);
    run(await collect(e.dataTransfer));
  });
  $("filepick").addEventListener("change", (e) => {
    const list = [...e.target.files].map((f) => ({ path: f.webkitRelativePath || f.name, file: f }));
    e.target.value = "";
    run(list);
  });
  $("openfiles").addEventListener("click", () => $("filepick").click());
  // For the browser test: the fallback digest against crypto.subtle's.
  window.lucentDrop = { sha256Fallback, modelScene };
})();
