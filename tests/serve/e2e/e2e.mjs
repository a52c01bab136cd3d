// End-to-end test of the cofs editor in a real browser: starts `cofs serve` on a free
// loopback port, drives Debian's chromium (/usr/bin/chromium, --no-sandbox) with
// playwright-core from npm (never `playwright install`), and checks the main workflow:
// load the page, generate a room, pick a variant, lock a bed's position, resample it,
// check the lock held, run outliers (scores listed, worst highlighted), ask "what goes
// here?" (heatmap), and save a screenshot.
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

// Starts the server and resolves with its URL (read from its log line).
function startServer() {
  const proc = spawn(bin, ["--threads", "1", "serve", "--port", "0", "--web", resolve(repo, "web")],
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

const { proc, url } = await startServer();
const browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
                                        args: ["--no-sandbox", "--disable-gpu"] });
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 860 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(url);
  await waitFor(page, "floors");
  await page.fill("#n", "4");
  await page.click("#generate");
  console.log(await waitFor(page, "generate"));
  if ((await page.$$("#gallery .thumb")).length !== 4) fail("expected 4 variants in the gallery");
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
  if (errors.length) fail("page errors: " + errors.join("; "));
  console.log("e2e OK");
} finally {
  await browser.close();
  proc.kill("SIGTERM");
}
