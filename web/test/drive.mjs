// Drive the built page in headless Chromium (Debian's /usr/bin/chromium, through playwright-core; no
// browser download) and write what it measured: tests/test_web.py runs this and checks the numbers
// against vs_paper.sim2sim. It asserts nothing itself beyond "the page answered".
//
//   node web/test/drive.mjs --dist web/dist --out out/web [--modes P20,PLS] [--seconds 8]
//
// Writes OUT/results.json and screenshots OUT/*.png. Exit 0 when every step ran (whatever the numbers),
// 1 when the browser or the page could not be driven (the message says why).

import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";
import { serve } from "../serve.mjs";

const FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync"];
const COMMAND = [0.5, 0, 0];
const VIEWPORT = { width: 1400, height: 980 };  // the whole page, for the screenshots
// vs_paper.sim2sim's "push" scenario: 150 N toward world -y for 0.1 s from t = 3 s
const SIM2SIM_PUSH = { start_s: 3.0, duration_s: 0.1, force_n: 150, angle_deg: -90, frame: "world" };

function opts() {
  const a = process.argv.slice(2);
  const get = (k, d) => (a.includes(k) ? a[a.indexOf(k) + 1] : d);
  return {
    dist: path.resolve(get("--dist", "web/dist")), out: path.resolve(get("--out", "out/web")),
    modes: get("--modes", null)?.split(","), seconds: Number(get("--seconds", "8")),
    chromium: process.env.CHROMIUM ?? "/usr/bin/chromium",
  };
}

async function openPage(ctx, base, query, log) {
  const page = await ctx.newPage();
  await page.setViewportSize(VIEWPORT);
  page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") log.push(`${m.type()}: ${m.text()}`); });
  page.on("pageerror", (e) => log.push(`pageerror: ${e.message}`));
  await page.goto(`${base}/index.html?${query}`);
  await page.waitForFunction(() => window.vsDemo?.ready !== undefined, null, { timeout: 120_000 });
  await page.evaluate(() => window.vsDemo.ready);
  return page;
}

const pageState = (page) => page.evaluate(() => ({
  ...window.vsDemo.getState(),
  error_box: document.getElementById("error").hidden ? null : document.getElementById("error").textContent,
  overlay: document.getElementById("overlay").hidden ? null : document.getElementById("overlay").textContent,
  status_box: document.getElementById("status").textContent,
  status_kind: document.getElementById("status").dataset.kind,
}));

async function timed(fn) {
  const t0 = performance.now();
  const r = await fn();
  return [r, (performance.now() - t0) / 1000];
}

/**
 * Bad exports, served by rewriting the page's requests (nothing on disk changes). `fresh`: open the page
 * with it (start-up path); else load it with vsDemo.load on a page that is already running another mode.
 */
function badInputs(dist) {
  const read = (p) => fs.readFileSync(path.join(dist, p));
  const pls = JSON.parse(read("export/PLS/deploy.json"));
  const p20 = JSON.parse(read("export/P20/deploy.json"));
  return {
    missing_policy: { fresh: true, mode: "PLS", routes: { "export/PLS/policy.onnx": null } },
    other_model: { fresh: true, mode: "PLS", routes: { "assets/go2.xml": Buffer.concat([read("assets/go2.xml"), Buffer.from("<!-- edited -->\n")]) } },
    unknown_mode: { fresh: true, mode: "NOPE", routes: {} },
    missing_deploy: { mode: "PLS", routes: { "export/PLS/deploy.json": null } },
    wrong_sha256: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, policy_sha256: "0".repeat(64) } } },
    // P20's network (48 -> 12) behind PLS's deploy.json (52 -> 16), its checksum made to match
    mixed_export: { mode: "PLS", routes: { "export/PLS/policy.onnx": read("export/P20/policy.onnx"),
      "export/PLS/deploy.json": { ...pls, policy_sha256: p20.policy_sha256 } } },
    wrong_action_size: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, action: { ...pls.action, size: 12 } } } },
  };
}

async function addRoutes(page, base, routes) {
  for (const [rel, body] of Object.entries(routes)) {
    await page.route(`${base}/${rel}*`, (route) => (body === null
      ? route.fulfill({ status: 404, body: "not found" })
      : route.fulfill({ status: 200, body: Buffer.isBuffer(body) ? body : JSON.stringify(body) })));
  }
}

/** After a bad export the page must stay usable: another mode loads and runs. */
const recoverWith = (page, mode) => page.evaluate(async (m) => {
  const r = await window.vsDemo.load(m);
  const s = r.ok ? await window.vsDemo.step(25) : null;
  return { ...r, state: s };
}, mode);

async function main() {
  const o = opts();
  if (!fs.existsSync(o.chromium)) {
    throw new Error(`no Chromium at ${o.chromium}: install Debian's package (apt-get install -y chromium) or set CHROMIUM=/path/to/chromium`);
  }
  fs.mkdirSync(o.out, { recursive: true });
  const server = await serve(o.dist, 0);
  const base = `http://127.0.0.1:${server.address().port}`;
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "vs-paper-chromium-"));
  const ctx = await chromium.launchPersistentContext(profile, { executablePath: o.chromium, headless: true, args: FLAGS });
  const res = { base, chromium: ctx.browser()?.version() ?? null, walks: {}, push_sim2sim: null, ui_push: null, bad: {}, console: [], timing: {} };
  try {
    const log = res.console;
    const [page, tLoad] = await timed(() => openPage(ctx, base, "mode=PLS&paused=1", log));
    res.timing.first_load_s = tLoad;
    res.info = await page.evaluate(() => window.vsDemo.info());
    res.first_state = await pageState(page);
    const modes = o.modes ?? res.info.manifest.modes;
    for (const mode of modes) {
      const [loaded, tl] = await timed(() => page.evaluate((m) => window.vsDemo.load(m), mode));
      if (!loaded.ok) {
        res.walks[mode] = { load_error: loaded.error };
        continue;
      }
      const [r, tr] = await timed(() => page.evaluate(([s, c]) => window.vsDemo.run({ seconds: s, command: c }), [o.seconds, COMMAND]));
      r.numbers = await page.evaluate(() => [...document.querySelectorAll("#numbers tbody tr")]
        .map((tr) => ({ section: tr.closest("table").dataset.section, cells: [...tr.cells].map((c) => c.textContent) })));
      r.kp_bars = await page.evaluate(() => [...document.querySelectorAll(".kp-bar")]
        .map((b) => ({ joint: b.dataset.joint, index: Number(b.dataset.index), text: b.querySelector(".val").textContent })));
      r.page = await pageState(page);
      r.load_s = tl;
      r.run_s = tr;
      res.walks[mode] = r;
      await page.screenshot({ path: path.join(o.out, `walk_${mode}.png`) });
    }
    if (modes.includes("PLS")) {
      await page.evaluate(() => window.vsDemo.load("PLS"));
      const [r, t] = await timed(() => page.evaluate(([s, c, p]) => window.vsDemo.run({ seconds: s, command: c, push: p }),
        [o.seconds, COMMAND, SIM2SIM_PUSH]));
      res.push_sim2sim = { ...r, run_s: t, push: SIM2SIM_PUSH };

      // the same robot through the page's own controls: keys for the command, the push form and button
      await page.evaluate(() => window.vsDemo.reset());
      await page.keyboard.press("x");  // stop, then W five times: 0.5 m/s forward
      for (let i = 0; i < 5; i++) await page.keyboard.press("w");
      const walk = await page.evaluate(() => window.vsDemo.step(100));
      await page.fill("#push-force", "150");
      await page.fill("#push-angle", "90");
      await page.fill("#push-duration", "0.1");
      await page.click("#push-btn");
      const during = await page.evaluate(() => window.vsDemo.step(3)).then(() => pageState(page));
      await page.screenshot({ path: path.join(o.out, "push_PLS.png") });
      const after = await page.evaluate(() => window.vsDemo.step(2 + 50 + 60)).then(() => pageState(page));
      await page.screenshot({ path: path.join(o.out, "recovered_PLS.png") });
      // a push no policy takes: the indicator must say "fell", and the robot lies damped (kp = 0)
      await page.fill("#push-force", "500");
      await page.fill("#push-duration", "0.3");
      await page.click("#view");  // focus off the form: keys typed into it are not commands
      await page.keyboard.press(" ");
      const fell = await page.evaluate(() => window.vsDemo.step(100)).then(() => pageState(page));
      await page.screenshot({ path: path.join(o.out, "fell_PLS.png") });
      res.ui_push = { before: walk, during, after, fell };
    }

    res.console_good = [...log];  // before the bad exports below make their own 404s on this page
    for (const [name, c] of Object.entries(badInputs(o.dist))) {
      let p = page, errors = [];
      if (c.fresh) {
        p = await ctx.newPage();
        await addRoutes(p, base, c.routes);
        p.on("pageerror", (e) => errors.push(`pageerror: ${e.message}`));
        await p.setViewportSize(VIEWPORT);
        await p.goto(`${base}/index.html?mode=${c.mode}`);
        await p.waitForFunction(() => window.vsDemo?.ready !== undefined);
        await p.evaluate(() => window.vsDemo.ready);
      } else {
        await p.evaluate(() => window.vsDemo.load("P50"));
        await addRoutes(p, base, c.routes);
        await p.evaluate((m) => window.vsDemo.load(m), c.mode);
      }
      const st = await pageState(p);
      await p.screenshot({ path: path.join(o.out, `bad_${name}.png`) });
      await p.unrouteAll();
      const recover = name === "other_model" ? null : await recoverWith(p, "P50");
      res.bad[name] = { ...st, page_errors: errors, recover };
      if (c.fresh) await p.close();
    }
    await page.close();
  } finally {
    await ctx.close();
    server.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
  fs.writeFileSync(path.join(o.out, "results.json"), JSON.stringify(res));
  console.log(`web/test/drive.mjs: wrote ${path.join(o.out, "results.json")} and screenshots`);
}

main().catch((e) => {
  console.error(`web/test/drive.mjs: ${e?.stack ?? e}`);
  process.exit(1);
});
