// The README's screenshot of the web page: a Cornell box job submitted from the editor, finished, with
// its convergence plot, and a few jobs in the list. Usage: node page_screenshot.mjs URL CHROMIUM PROFILE OUT.png SCENE.json
import { createRequire } from "node:module";
import fs from "node:fs";

const require = createRequire(process.env.NODE_PATH + "/");
const { chromium } = require("playwright-core");
const [base, executablePath, profile, out, scenePath] = process.argv.slice(2);
const scene = JSON.parse(fs.readFileSync(scenePath, "utf8"));
scene.render.spp = 1 << 20;
scene.render.seconds = 15;

const context = await chromium.launchPersistentContext(profile, {
  executablePath, headless: true, viewport: { width: 1200, height: 1000 },
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"],
});
try {
  const page = await context.newPage();
  await page.goto(base + "/");
  // Two finished jobs of the page's examples for the list, then the Cornell box from the editor.
  await page.evaluate(async () => {
    for (const name of ["spheres (path)", "point light (whitted)"]) {
      const sel = document.getElementById("example");
      sel.value = name;
      sel.dispatchEvent(new Event("change"));
      const r = await fetch("/v1/jobs", { method: "POST", headers: { "Content-Type": "application/json" },
                                          body: document.getElementById("scene").value });
      const { id } = await r.json();
      for (;;) {
        const s = await (await fetch("/v1/jobs/" + id)).json();
        if (s.state === "done") break;
        await new Promise((ok) => setTimeout(ok, 200));
      }
    }
  });
  await page.evaluate((text) => { document.getElementById("scene").value = text; }, JSON.stringify(scene, null, 2));
  await page.click("#submit");
  await page.waitForFunction(() => new URL(location.href).searchParams.get("job") &&
                             document.getElementById("state").textContent === "done", null, { timeout: 120000 });
  await page.waitForFunction(() => { const i = document.getElementById("preview"); return i.complete && i.naturalWidth > 0; });
  await page.waitForFunction(() => document.querySelector("#plot polyline") !== null);
  await page.waitForTimeout(2500);  // the job list's thumbnails
  await page.screenshot({ path: out });
  console.log("wrote " + out);
} finally {
  await context.close();
}
