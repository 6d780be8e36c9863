// Drives the web preview in headless chromium: submit a scene, watch the image change at least twice,
// see the job end done with a convergence plot, screenshot it; an invalid scene shows its JSON pointer;
// /?job=ID reopens the job.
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
  await page.waitForFunction(() => document.querySelector("#plot polyline") !== null, null, { timeout: 10000 });
  // The final image replaces the last partial one; wait for it to load.
  await page.waitForFunction(() => { const i = document.getElementById("preview"); return i.complete && i.naturalWidth > 0; },
                             null, { timeout: 10000 });
  const width = await page.evaluate(() => document.getElementById("preview").naturalWidth);
  assert.equal(width, 128);
  const url = new URL(page.url());
  const id = url.searchParams.get("job");
  assert.match(id, /^[0-9a-f]{16}$/);
  await page.screenshot({ path: shot, fullPage: true });

  // Bad scene: the server's error with its pointer.
  await page.selectOption("#example", "invalid (shows the pointer)");
  await page.click("#submit");
  await page.waitForFunction(() => document.getElementById("error").textContent.includes("/shapes/0/material"),
                             null, { timeout: 10000 });

  // /?job=ID opens the finished job.
  const again = await context.newPage();
  await again.goto(base + "/?job=" + id);
  await again.waitForFunction(() => document.getElementById("state").textContent === "done", null, { timeout: 10000 });
  console.log(`ok: ${count} image loads, job ${id}, screenshot ${shot}`);
} finally {
  await context.close();
}
