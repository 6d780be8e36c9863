// Drives the web preview in headless chromium: submit a scene, watch the image change at least twice,
// see the job end done with a convergence plot, screenshot it; an invalid scene shows its JSON pointer
// next to the offending line of the editor; the recent-jobs list shows the jobs newest first with their
// thumbnails, pages, and opens a job (with its own scene) on a click; /?job=ID reopens the job and loads
// that job's scene into the editor.
import { createRequire } from "node:module";
import assert from "node:assert/strict";

const require = createRequire(process.env.NODE_PATH + "/");
const { chromium } = require("playwright-core");
const [base, executablePath, profile, shot] = process.argv.slice(2);

const context = await chromium.launchPersistentContext(profile, {
  executablePath,
  headless: true,
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});
try {
  const page = await context.newPage();
  page.on("pageerror", (e) => { console.error("page error:", e); process.exitCode = 1; });
  await page.goto(base + "/");
  await page.selectOption("#example", "spheres (path)");
  // A 2.5 s time budget: enough passes for several partial images.
  const scene = JSON.parse(await page.inputValue("#scene"));
  scene.render.spp = 1 << 20;
  scene.render.seconds = 2.5;
  await page.fill("#scene", JSON.stringify(scene, null, 2));
  await page.click("#submit");
  await page.waitForFunction(() => Number(document.getElementById("preview").dataset.count || 0) >= 3,
                             null, { timeout: 30000 });
  const srcs = new Set();
  for (let i = 0; i < 3; i++) {
    srcs.add(await page.getAttribute("#preview", "src"));
    await page.waitForTimeout(300);
  }
  await page.waitForFunction(() => document.getElementById("state").textContent === "done", null, { timeout: 30000 });
  const count = Number(await page.getAttribute("#preview", "data-count"));
  assert.ok(count >= 3, `image changed ${count - 1} times`);
  const progress = await page.textContent("#progress");
  assert.match(progress, /spp \d+/);
  await page.waitForFunction(() => document.querySelector("#plot polyline") !== null, null, { timeout: 30000 });
  // The final image replaces the last partial one; wait for it to load.
  await page.waitForFunction(() => { const i = document.getElementById("preview"); return i.complete && i.naturalWidth > 0; },
                             null, { timeout: 30000 });
  const width = await page.evaluate(() => document.getElementById("preview").naturalWidth);
  assert.equal(width, 128);
  const url = new URL(page.url());
  const id = url.searchParams.get("job");
  assert.match(id, /^[0-9a-f]{16}$/);
  await page.screenshot({ path: shot, fullPage: true });

  const firstScene = scene;

  // The job list: the finished job on top, its size, spp and a thumbnail of at most 96 px.
  const rowOf = (jobId) => `#joblist tbody tr[data-id="${jobId}"]`;
  await page.waitForFunction((sel) => { const r = document.querySelector(sel);
    return r && r.querySelector(".badge").textContent === "done"; }, rowOf(id), { timeout: 30000 });
  const firstRow = await page.evaluate(() => {
    const tr = document.querySelector("#joblist tbody tr");
    return { id: tr.dataset.id, cells: [...tr.cells].map((c) => c.textContent) };
  });
  assert.equal(firstRow.id, id);
  assert.equal(firstRow.cells[4], "128\u00d796");
  assert.match(firstRow.cells[5], /^\d+ \/ 1048576$/);
  await page.waitForFunction((sel) => { const i = document.querySelector(sel + " img");
    return i && i.complete && i.naturalWidth > 0; }, rowOf(id), { timeout: 30000 });
  const thumb = await page.evaluate((sel) => { const i = document.querySelector(sel + " img");
    return [i.naturalWidth, i.naturalHeight]; }, rowOf(id));
  assert.deepEqual(thumb, [96, 72]);  // 128x96 box-filtered to a longer side of 96

  // Bad scene: the server's error with its pointer, marked on the editor line of the offending value.
  await page.selectOption("#example", "invalid (shows the pointer)");
  await page.click("#submit");
  await page.waitForFunction(() => document.getElementById("error").textContent.includes("/shapes/0/material"),
                             null, { timeout: 30000 });
  const marker = await page.evaluate(() => {
    const m = document.getElementById("marker"), text = document.getElementById("scene").value;
    const want = text.split("\n").findIndex((l) => l.includes('"material": "missing"')) + 1;
    const bad = document.querySelector("#gutter .bad");
    return { hidden: m.hidden, line: Number(m.dataset.line), want, text: m.textContent,
             gutter: bad && Number(bad.textContent), top: m.getBoundingClientRect().top,
             lineTop: document.getElementById("scene").getBoundingClientRect().top };
  });
  assert.equal(marker.hidden, false);
  assert.ok(marker.want > 1);
  assert.equal(marker.line, marker.want);
  assert.equal(marker.gutter, marker.want);
  assert.match(marker.text, /\/shapes\/0\/material: unknown material 'missing'/);
  await page.screenshot({ path: shot.replace(/\.png$/, "-error.png") });
  // A syntax error is marked at the line the parser stopped on.
  await page.fill("#scene", '{\n  "film": {"width": 8},\n  "render": {"spp": 4,,}\n}');
  await page.click("#submit");
  await page.waitForFunction(() => document.getElementById("marker").dataset.line === "3", null, { timeout: 30000 });

  // More jobs, to page through: five tiny ones by the API, then the list at 5 per page.
  const tiny = { film: { width: 8, height: 8 }, render: { spp: 1 }, camera: { position: [0, 0, 3], look_at: [0, 0, 0] } };
  const more = await page.evaluate(async (doc) => {
    const out = [];
    for (let i = 0; i < 5; i++) {
      const r = await fetch("/v1/jobs", { method: "POST", headers: { "Content-Type": "application/json" },
                                          body: JSON.stringify(doc) });
      out.push((await r.json()).id);
    }
    return out;
  }, tiny);
  await page.selectOption("#pagesize", "5");
  await page.waitForFunction((newest) => { const r = document.querySelector("#joblist tbody tr");
    return r && r.dataset.id === newest; }, more[4], { timeout: 30000 });
  const ids = () => page.evaluate(() => [...document.querySelectorAll("#joblist tbody tr")].map((r) => r.dataset.id));
  assert.deepEqual(await ids(), [...more].reverse());
  assert.equal(await page.isDisabled("#older"), false);
  assert.equal(await page.isDisabled("#newer"), true);
  await page.click("#older");
  await page.waitForFunction(() => document.getElementById("joblist").dataset.page === "2", null, { timeout: 30000 });
  assert.deepEqual(await ids(), [id]);  // the first job, alone on page 2
  await page.screenshot({ path: shot.replace(/\.png$/, "-jobs.png"), fullPage: true });

  // A click opens the job and loads its own scene into the editor.
  await page.click(rowOf(id));
  await page.waitForFunction((jobId) => document.getElementById("scene").dataset.job === jobId, id, { timeout: 30000 });
  assert.deepEqual(JSON.parse(await page.inputValue("#scene")), firstScene);
  assert.equal(new URL(page.url()).searchParams.get("job"), id);
  await page.waitForFunction(() => document.getElementById("state").textContent === "done", null, { timeout: 30000 });
  assert.equal(await page.getAttribute(rowOf(id), "class"), "current");

  // /?job=ID opens the finished job with that job's scene in the editor (not an example).
  const again = await context.newPage();
  again.on("pageerror", (e) => { console.error("page error:", e); process.exitCode = 1; });
  await again.goto(base + "/?job=" + id);
  await again.waitForFunction(() => document.getElementById("state").textContent === "done", null, { timeout: 30000 });
  await again.waitForFunction((jobId) => document.getElementById("scene").dataset.job === jobId, id, { timeout: 30000 });
  const loaded = JSON.parse(await again.inputValue("#scene"));
  assert.deepEqual(loaded, firstScene);
  assert.equal(loaded.render.seconds, 2.5);
  // And a tiny job's own scene, which differs from every example.
  const other = await context.newPage();
  await other.goto(base + "/?job=" + more[0]);
  await other.waitForFunction((jobId) => document.getElementById("scene").dataset.job === jobId, more[0], { timeout: 30000 });
  assert.deepEqual(JSON.parse(await other.inputValue("#scene")), tiny);
  await again.waitForFunction(() => { const i = document.getElementById("preview"); return i.complete && i.naturalWidth > 0; },
                              null, { timeout: 30000 });
  await again.screenshot({ path: shot.replace(/\.png$/, "-reopened.png"), fullPage: true });
  console.log(`ok: ${count} image loads, job ${id}, screenshots ${shot} and -error, -jobs, -reopened`);
} finally {
  await context.close();
}
