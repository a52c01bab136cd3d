// End-to-end test of the cofs editor in a real browser: starts `cofs serve` on a free
// loopback port, drives Debian's chromium (/usr/bin/chromium, --no-sandbox) with
// playwright-core from npm (never `playwright install`), and checks the main workflow:
// load the page, draw an L-shaped floor on the grid with mouse clicks (a bowtie is
// refused first, with its message), generate rooms on it (the floor comes back exactly
// as drawn), pick a variant, lock a bed's position, resample it, check the lock held,
// run outliers (scores listed, worst highlighted), ask "what goes here?" (heatmap),
// save a screenshot, undo / redo; last, a generate answered by a second server with a
// 1 ms request timeout shows its 503 message on the page.
//
//   cd tests/serve/e2e && npm install && node e2e.mjs [--screenshot ../../../docs/img/editor.png]
// Environment: COFS_BIN (default <repo>/build/cofs), CHROMIUM (default /usr/bin/chromium).
import { spawn } from "node:child_process";
import { dirname, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { mkdirSync } from "node:fs";
import { chromium } from "playwright-core";

const here = dirname(fileURLToPath(import.meta.url));
const repo = resolve(here, "../../..");
const bin = process.env.COFS_BIN || resolve(repo, "build/cofs");
const shotArg = process.argv.indexOf("--screenshot");
const screenshot = shotArg > 0 ? resolve(process.argv[shotArg + 1]) : null;

function fail(msg) {
  console.error("e2e FAILED: " + msg);
  process.exitCode = 1;
  throw new Error(msg);
}

// Starts a server (extra: more `serve` options) and resolves with its URL (read from its
// log line).
function startServer(extra = []) {
  const proc = spawn(bin, ["--threads", "1", "serve", "--port", "0", "--web", resolve(repo, "web"), ...extra],
                     { cwd: repo, env: { ...process.env, OMP_NUM_THREADS: "1" }, stdio: ["ignore", "pipe", "pipe"] });
  return new Promise((ok, bad) => {
    let log = "";
    const timer = setTimeout(() => bad(new Error("server did not start: " + log)), 60000);
    const onData = (d) => {
      log += d.toString();
      const m = log.match(/http:\/\/127\.0\.0\.1:(\d+)\//);
      if (m) { clearTimeout(timer); ok({ proc, url: `http://127.0.0.1:${m[1]}/` }); }
    };
    proc.stdout.on("data", onData);
    proc.stderr.on("data", onData);
    proc.on("exit", (code) => bad(new Error(`server exited (${code}): ${log}`)));
  });
}

// Waits until the status line reports `label` done (or an error).
async function waitFor(page, label) {
  await page.waitForFunction((l) => {
    const s = document.getElementById("status");
    return !document.body.classList.contains("busy") && s.textContent.startsWith(l + ":");
  }, label, { timeout: 120000 });
  const s = await page.$eval("#status", (e) => ({ text: e.textContent, error: e.classList.contains("error") }));
  if (s.error) fail(`${label}: ${s.text}`);
  return s.text;
}

// Clicks the grid point (x, z) (metres) of the editor's SVG.
async function clickGrid(page, [x, z]) {
  const [cx, cy] = await page.evaluate(([px, pz]) => {
    const svg = document.getElementById("editor");
    const p = svg.createSVGPoint();
    p.x = px;
    p.y = pz;
    const q = p.matrixTransform(svg.getScreenCTM());
    return [q.x, q.y];
  }, [x, z]);
  await page.mouse.click(cx, cy);
}

async function statusOf(page) {
  return page.$eval("#status", (e) => ({ text: e.textContent, error: e.classList.contains("error") }));
}

const t0 = Date.now();
const [{ proc, url }, short] = await Promise.all([startServer(), startServer(["--request-timeout", "0.001"])]);
const browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
                                        args: ["--no-sandbox", "--disable-gpu"] });
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 860 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(url);
  await waitFor(page, "floors");

  // Draw: a bowtie is refused on closing (Enter), with the page's message; Escape cancels.
  await page.click("#draw");
  for (const p of [[0, 0], [1, 0], [0, 1], [1, 1]]) await clickGrid(page, p);
  await page.keyboard.press("Enter");
  const bow = await statusOf(page);
  if (!bow.error || !/crosses itself/.test(bow.text)) fail(`bowtie not refused: ${bow.text}`);
  console.log("bowtie: " + bow.text);
  await page.keyboard.press("Escape");
  if (await page.evaluate(() => window.cofsApp.drawer.active)) fail("Escape did not cancel drawing");
  // An L shape (counter-clockwise in x, z, as the page orients it), a misclick removed with
  // Backspace, closed by clicking the first vertex.
  const lShape = [[-2, -1.5], [2, -1.5], [2, 0.5], [0, 0.5], [0, 1.5], [-2, 1.5]];
  await page.click("#draw");
  for (const p of lShape.slice(0, 3)) await clickGrid(page, p);
  await clickGrid(page, [2.75, 2.75]);
  await page.keyboard.press("Backspace");
  for (const p of lShape.slice(3)) await clickGrid(page, p);
  await clickGrid(page, lShape[0]);
  await page.waitForFunction(() => !document.body.classList.contains("drawing") && !document.body.classList.contains("busy"),
                             null, { timeout: 30000 });
  const drawn = await statusOf(page);
  if (drawn.error) fail(`drawing the L: ${drawn.text}`);
  const current = await page.evaluate(() => window.cofsApp.editor.scene.floor.polygons);
  if (JSON.stringify(current) !== JSON.stringify([lShape])) fail(`drawn floor ${JSON.stringify(current)} is not the L`);
  console.log(drawn.text);

  await page.fill("#n", "4");
  await page.click("#generate");
  console.log(await waitFor(page, "generate"));
  if ((await page.$$("#gallery .thumb")).length !== 4) fail("expected 4 variants in the gallery");
  const onFloor = await page.evaluate((ring) => window.cofsApp.variants.map((l) => {
    const inside = ([x, z]) => {  // even-odd rule
      let c = false;
      for (let i = 0, j = ring.length - 1; i < ring.length; j = i++) {
        const [xi, zi] = ring[i], [xj, zj] = ring[j];
        if ((zi > z) !== (zj > z) && x < (xj - xi) * (z - zi) / (zj - zi) + xi) c = !c;
      }
      return c;
    };
    return { floor: JSON.stringify(l.floor.polygons), objects: l.objects.length,
             inside: l.objects.filter((o) => inside([o.position[0], o.position[2]])).length };
  }), lShape);
  for (const v of onFloor) {
    if (v.floor !== JSON.stringify([lShape])) fail(`a variant's floor is ${v.floor}, not the drawn L`);
    if (!v.objects || !v.inside) fail(`a variant on the L has ${v.objects} objects, ${v.inside} on the floor`);
  }
  console.log("on the drawn L: " + onFloor.map((v) => `${v.inside}/${v.objects}`).join(", ") + " objects on the floor");
  await page.click("#thumb-1");

  // A bed: the first one in the layout, else add one.
  let bed = await page.evaluate(() => window.cofsApp.editor.scene.objects.findIndex((o) => /bed/.test(o.class)));
  if (bed < 0) {
    await page.selectOption("#add-class", "double_bed");
    await page.click("#add");
    await waitFor(page, "add");
    bed = await page.evaluate(() => window.cofsApp.editor.selected);
  }
  await page.evaluate((i) => window.cofsApp.editor.select(i), bed);
  await page.check('[data-lock="position"]');
  const before = await page.evaluate((i) => JSON.parse(JSON.stringify(window.cofsApp.editor.scene.objects[i])), bed);
  for (let k = 0; k < 3; ++k) {
    await page.click("#resample");
    await waitFor(page, "resample");
  }
  const after = await page.evaluate((i) => window.cofsApp.editor.scene.objects[i], bed);
  if (JSON.stringify(after.position) !== JSON.stringify(before.position)) {
    fail(`the locked position moved: ${before.position} -> ${after.position}`);
  }
  console.log(`lock held: ${before.class} at ${before.position}; resampled to ${after.class}, size ${after.half_size}, yaw ${after.yaw}`);

  await page.click("#outliers");
  await waitFor(page, "outliers");
  const scores = await page.$$eval("#scores li", (l) => l.map((e) => e.textContent));
  if (!scores.length) fail("no outlier scores listed");
  if (!(await page.$("#editor .obj.worst"))) fail("the worst object is not highlighted");
  console.log("outliers: " + scores.join("; "));

  await page.check("#heatmap-mode");
  await page.selectOption("#heatmap-class", "nightstand");
  const box = await page.$eval("#editor .floor", (e) => { const r = e.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; });
  await page.mouse.click(box[0] + box[2] * 0.3, box[1] + box[3] * 0.3);
  await waitFor(page, "heatmap");
  if (!(await page.$("#editor .heat rect"))) fail("no heatmap drawn");
  if (!(await page.$$("#query li")).length) fail("no class list for the clicked point");
  if (screenshot) {
    mkdirSync(dirname(screenshot), { recursive: true });
    await page.screenshot({ path: screenshot });
    console.log("screenshot: " + screenshot);
  }
  // Undo the three resamples, then redo them: the bed comes back where it was.
  for (let k = 0; k < 3; ++k) await page.click("#undo");
  for (let k = 0; k < 3; ++k) await page.click("#redo");
  const redone = await page.evaluate((i) => window.cofsApp.editor.scene.objects[i], bed);
  if (JSON.stringify(redone) !== JSON.stringify(after)) fail("undo / redo did not restore the layout");

  // A generate past the request timeout: the second server (1 ms) answers it with 503,
  // and the page shows the server's message.
  await page.route("**/api/generate", async (route) =>
    route.fulfill({ response: await route.fetch({ url: short.url + "api/generate" }) }));
  await page.click("#generate");
  await page.waitForFunction(() => !document.body.classList.contains("busy") &&
                             document.getElementById("status").textContent.startsWith("generate:"), null, { timeout: 30000 });
  const timedOut = await statusOf(page);
  if (!timedOut.error || !/limit of 0\.001 s/.test(timedOut.text) || !/--request-timeout/.test(timedOut.text)) {
    fail(`the timeout was not shown: ${timedOut.text}`);
  }
  console.log("timeout shown: " + timedOut.text);
  await page.unroute("**/api/generate");
  if (errors.length) fail("page errors: " + errors.join("; "));
  console.log(`e2e OK (${((Date.now() - t0) / 1000).toFixed(1)} s)`);
} finally {
  await browser.close();
  proc.kill("SIGTERM");
  short.proc.kill("SIGTERM");
}
