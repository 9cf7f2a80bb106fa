// Drive the built page in headless Chromium (Debian's /usr/bin/chromium, through playwright-core; no
// browser download) and write what it measured: tests/test_web.py runs this and checks the numbers
// against vs_paper.sim2sim. It asserts nothing itself beyond "the page answered".
//
//   node web/test/drive.mjs --dist web/dist --out out/web [--modes P20,PLS] [--seconds 8]
//
// Writes OUT/results.json and screenshots OUT/*.png (the README's: OUT/screenshot_desktop.png and
// OUT/screenshot_phone.png). Exit 0 when every step ran (whatever the numbers),
// 1 when the browser or the page could not be driven (the message says why).

import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";
import { serve } from "../serve.mjs";
import { fallbacks, runBad } from "./drive_bad.mjs";
import { arrow, farWalk, roughWalk, slowTaps, tenPushesFull } from "./drive_push.mjs";
import { camera, deadband, kpReadout, keysAfterMouse, layouts, pushForm, quality } from "./drive_ui.mjs";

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

const VS_MODES = ["PJS", "PLS", "IJS", "HJLS", "PLS_blind"];  // the variable-stiffness exports
const SCENARIO_RUNS = ["rough", "payload"];  // PLS in sim2sim's other scenarios, compared like the walks

/** The manifest's default push at 10 times, standing and at 0.5 m/s, each variable-stiffness mode. */
async function defaultPush(page, modes, manifest) {
  const d = manifest.pushes.default, out = {};
  const push = { force_n: d.force_n, angle_deg: d.angle_deg, duration_s: d.duration_s, frame: "heading" };
  for (const mode of modes) {
    await page.evaluate((m) => window.vsDemo.load(m), mode);
    out[mode] = {};
    for (const vx of d.speeds_mps) {
      const r = await page.evaluate((a) => window.vsDemo.pushTrials(a), { command: [vx, 0, 0], push, times: d.times_s, after_s: d.after_s });
      out[mode][vx] = r.map(({ t, fell, fall_time, ticks }) => ({ t, fell, fall_time, ticks }));
    }
  }
  // a trial is the episode a fresh run with that push gives: the same final state, to the bit
  await page.evaluate(() => window.vsDemo.load("PLS"));
  const t = d.times_s[3], trial = (await page.evaluate((a) => window.vsDemo.pushTrials(a),
    { command: [0.5, 0, 0], push, times: [d.times_s[0], t], after_s: 1 }))[1];
  const fresh = await page.evaluate((a) => window.vsDemo.run(a),
    { seconds: trial.ticks * 0.02, command: [0.5, 0, 0], push: { ...push, start_s: t } });
  return { trials: out, same_as_fresh: { trial: trial.qpos_end, fresh: fresh.qpos.at(-1), ticks: [trial.ticks, fresh.ticks] } };
}

/**
 * What the first load sends: the server's answer to a browser that takes gzip (ONNX Runtime's binary), and
 * every resource a fresh page loads, as sent and as read (the Resource Timing sizes).
 */
async function transfer(base, ctx) {
  const r = await fetch(`${base}/vendor/ort/ort-wasm-simd-threaded.wasm`, { headers: { "accept-encoding": "gzip" } });
  const wasm = { encoding: r.headers.get("content-encoding"), vary: r.headers.get("vary"), bytes: (await r.arrayBuffer()).byteLength };
  const page = await ctx.newPage();
  await page.goto(`${base}/index.html?paused=1`);
  await page.waitForFunction(() => window.vsDemo?.ready);
  await page.evaluate(() => window.vsDemo.ready);
  const entries = await page.evaluate(() => performance.getEntriesByType("resource").map((e) => ({ name: e.name,
    sent: e.encodedBodySize, read: e.decodedBodySize })));
  const log = await page.evaluate(() => window.vsDemo.getState().load_log);
  await page.close();
  return { wasm, entries, load_log: log };
}

/** The visitor's side (drive_ui.mjs, drive_push.mjs) on the page, each part timed into `timing`. */
async function driveUi(page, modes, out, timing) {
  const ui = {};
  for (const [name, fn] of Object.entries({ keys: keysAfterMouse, deadband, push_form: pushForm, kp: kpReadout, camera,
    quality })) {
    const [r, t] = await timed(() => fn(page));
    ui[name] = r;
    timing[`ui_${name}_s`] = t;
  }
  const shot = (f) => path.join(out, f);
  for (const [name, fn] of Object.entries({ slow_taps: (p) => slowTaps(p, modes), far_walk: (p) => farWalk(p, shot),
    rough_walk: (p) => roughWalk(p, shot), arrow: (p) => arrow(p, shot), ten_pushes: tenPushesFull })) {
    const [r, t] = await timed(() => fn(page));
    ui[name] = r;
    timing[`ui_${name}_s`] = t;
  }
  return ui;
}

/** PLS and sim2sim's push through the hook, then the same robot through the page's own keys, form and button. */
async function plsPush(page, o) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  const [r, t] = await timed(() => page.evaluate(([s, c, p]) => window.vsDemo.run({ seconds: s, command: c, push: p }),
    [o.seconds, COMMAND, SIM2SIM_PUSH]));
  const pushSim2sim = { ...r, run_s: t, push: SIM2SIM_PUSH };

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
  return { push_sim2sim: pushSim2sim, ui_push: { before: walk, during, after, fell } };
}

async function main() {
  const t0 = performance.now();
  const o = opts();
  if (!fs.existsSync(o.chromium)) {
    throw new Error(`no Chromium at ${o.chromium}: install Debian's package (apt-get install -y chromium) or set CHROMIUM=/path/to/chromium`);
  }
  fs.mkdirSync(o.out, { recursive: true });
  const server = await serve(o.dist, 0);
  const base = `http://127.0.0.1:${server.address().port}`;
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "vs-paper-chromium-"));
  const ctx = await chromium.launchPersistentContext(profile, { executablePath: o.chromium, headless: true, args: FLAGS });
  const res = { base, chromium: ctx.browser()?.version() ?? null, walks: {}, push_sim2sim: null, ui_push: null, scenarios: {}, bad: {}, console: [], timing: {} };
  try {
    const log = res.console;
    const [page, tLoad] = await timed(() => openPage(ctx, base, "mode=PLS&paused=1", log));
    res.timing.first_load_s = tLoad;
    res.info = await page.evaluate(() => window.vsDemo.info());
    res.first_state = await pageState(page);
    res.looks = { first: (await pageState(page)).view, footer: await page.$eval("#versions", (e) => e.textContent),
      spheres: await page.evaluate(() => window.vsDemo.look("spheres")), meshes: await page.evaluate(() => window.vsDemo.look("meshes")) };
    res.first_form = await page.evaluate(() => ["push-force", "push-angle", "push-duration"].map((id) => document.getElementById(id).value));
    const modes = o.modes ?? res.info.manifest.modes;
    const tWalks = performance.now();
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
    res.timing.walks_s = (performance.now() - tWalks) / 1000;
    if (modes.includes("PLS")) Object.assign(res, await plsPush(page, o));

    res.console_good = [...log];  // before the bad exports below make their own 404s on this page
    const [dp, tPush] = await timed(() => defaultPush(page, modes.filter((m) => VS_MODES.includes(m)), res.info.manifest));
    res.default_push = { ...dp, wall_s: tPush };
    await page.evaluate(() => window.vsDemo.load("PLS"));
    await page.evaluate(() => window.vsDemo.setCommand([0.3, 0, 0]));
    await page.evaluate(() => window.vsDemo.step(100));
    await page.click("#push-paper");
    const paper = await page.evaluate(() => window.vsDemo.step(2)).then(() => pageState(page));
    res.paper_push = { during: paper, note: await page.$eval("#push-note", (e) => e.textContent),
      form: await page.$eval("#push-force", (e) => e.value) };
    for (const sc of SCENARIO_RUNS) {
      const st = await page.evaluate((x) => window.vsDemo.scenario(x), sc);
      const r = await page.evaluate(([s, c]) => window.vsDemo.run({ seconds: s, command: c }), [o.seconds, COMMAND]);
      res.scenarios[sc] = { ...r, load: st, page: await pageState(page) };
      await page.screenshot({ path: path.join(o.out, `scenario_${sc}.png`) });
    }
    await page.evaluate(() => window.vsDemo.scenario("flat"));
    res.ui = await driveUi(page, modes, o.out, res.timing);
    res.transfer = await transfer(base, ctx);
    const [lay, tLay] = await timed(() => layouts(ctx, base, o.out, log));
    res.layouts = lay;
    res.timing.layouts_s = tLay;
    fs.copyFileSync(path.join(o.out, "screen_1400x980.png"), path.join(o.out, "screenshot_desktop.png"));
    fs.copyFileSync(path.join(o.out, "screen_390x844.png"), path.join(o.out, "screenshot_phone.png"));
    res.console_ui = log.slice(res.console_good.length);
    const [bad, tBad] = await timed(() => runBad(ctx, base, o.dist, page, pageState, VIEWPORT, (f) => path.join(o.out, f)));
    res.bad = bad;
    res.timing.bad_s = tBad;
    const [fb, tFb] = await timed(() => fallbacks(ctx, base, o.dist, pageState, VIEWPORT));
    res.fallbacks = fb;
    res.timing.fallbacks_s = tFb;
    await page.close();
  } finally {
    await ctx.close();
    server.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
  res.timing.total_s = (performance.now() - t0) / 1000;
  fs.writeFileSync(path.join(o.out, "results.json"), JSON.stringify(res));
  console.log(`web/test/drive.mjs: wrote ${path.join(o.out, "results.json")} and screenshots`);
}

main().catch((e) => {
  console.error(`web/test/drive.mjs: ${e?.stack ?? e}`);
  process.exit(1);
});
