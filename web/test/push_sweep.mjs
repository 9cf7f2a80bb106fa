// Which push does each export survive? The page's own physics and policy (window.vsDemo.pushTrials) in
// headless Chromium: for each mode, command and force, the same push at several times; prints a table and
// writes it as JSON. This is how the page's default push was chosen (README, "In the browser").
//
//   node web/test/push_sweep.mjs --dist web/dist [--modes PJS,PLS] [--forces 100,150,200] [--angle 90]
//        [--duration 0.1] [--speeds 0,0.5] [--times 2.5:3.4:0.1] [--after 5] [--out out/web/push_sweep.json]
//        [--write web/pushes.json --name default|paper]
//
// --write puts the result into that file under --name, keeping its other entries: the push is the largest
// of --forces that every mode of --modes survives at >= 9 of the push times at each of --speeds (the page's
// default push, chosen so: `--name default`), or the one force given (`--name paper`). The build copies
// web/pushes.json into the manifest; the page's push form starts at "default" and offers "paper".

import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";
import { serve } from "../serve.mjs";

const FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"];

function opts() {
  const a = process.argv.slice(2);
  const get = (k, d) => (a.includes(k) ? a[a.indexOf(k) + 1] : d);
  const nums = (k, d) => get(k, d).split(",").map(Number);
  const [t0, t1, dt] = get("--times", "2.5:3.4:0.1").split(":").map(Number);
  const times = [];
  for (let t = t0; t <= t1 + 1e-9; t += dt) times.push(Math.round(t * 1000) / 1000);
  const o = {
    dist: path.resolve(get("--dist", "web/dist")), out: path.resolve(get("--out", "out/web/push_sweep.json")),
    modes: get("--modes", "PJS,PLS,IJS,HJLS,PLS_blind").split(","), forces: nums("--forces", "100,150,200"),
    angle: Number(get("--angle", "90")), duration: Number(get("--duration", "0.1")), speeds: nums("--speeds", "0,0.5"),
    times, after: Number(get("--after", "5")), chromium: process.env.CHROMIUM ?? "/usr/bin/chromium",
    write: get("--write", null), name: get("--name", null),
  };
  if (o.write && !["default", "paper"].includes(o.name)) throw new Error("--write needs --name default or --name paper");
  if (o.name === "paper" && o.forces.length !== 1) throw new Error("--name paper takes the one force of --forces");
  for (const [k, v] of Object.entries(o)) {
    if ([v].flat().some((x) => typeof x === "number" && !Number.isFinite(x))) throw new Error(`--${k}: not a number list`);
  }
  return o;
}

const NEED = 9;  // of the 10 push times

/** The chosen push and what it measured, into o.write under o.name (see the header). */
function write(o, rows, chromiumVersion) {
  const sweep = o.forces.map((f) => ({ force_n: f, min_recovered: Math.min(...rows.filter((r) => r.force_n === f).map((r) => r.recovered)) }));
  const ok = sweep.filter((s) => s.min_recovered >= Math.min(NEED, o.times.length));
  if (!ok.length && o.name === "default") throw new Error(`no force of ${o.forces} is survived ${NEED}/${o.times.length} times by every mode`);
  const force = o.name === "paper" ? o.forces[0] : Math.max(...ok.map((s) => s.force_n));
  const file = o.write && fs.existsSync(o.write) ? JSON.parse(fs.readFileSync(o.write, "utf8")) : {};
  file[o.name] = {
    force_n: force, angle_deg: o.angle, duration_s: o.duration, frame: "heading",
    rule: o.name === "paper" ? "as given" : `the largest force of the sweep that every mode survives at >= ${NEED} of the push times, at each speed`,
    modes: o.modes, speeds_mps: o.speeds, times_s: o.times, after_s: o.after,
    measured: rows.filter((r) => r.force_n === force).map(({ mode, vx, recovered, trials }) => ({ mode, vx, recovered, trials })),
    sweep, how: `web/test/push_sweep.mjs in headless Chromium ${chromiumVersion}, the page's own physics and policy, ` +
      `${new Date().toISOString().slice(0, 10)}`,
  };
  fs.writeFileSync(o.write, `${JSON.stringify(file, null, 1)}\n`);
  console.log(`${o.write}: ${o.name} = ${force} N toward ${o.angle}° for ${o.duration} s`);
}

async function main() {
  const o = opts();
  const server = await serve(o.dist, 0);
  const base = `http://127.0.0.1:${server.address().port}`;
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "vs-paper-sweep-"));
  const ctx = await chromium.launchPersistentContext(profile, { executablePath: o.chromium, headless: true, args: FLAGS });
  const rows = [];
  const chromiumVersion = ctx.browser()?.version() ?? "unknown";
  try {
    const page = await ctx.newPage();
    await page.goto(`${base}/index.html?paused=1`);
    await page.waitForFunction(() => window.vsDemo?.ready !== undefined);
    await page.evaluate(() => window.vsDemo.ready);
    for (const mode of o.modes) {
      const r = await page.evaluate((m) => window.vsDemo.load(m), mode);
      if (!r.ok) throw new Error(`${mode}: ${r.error}`);
      for (const vx of o.speeds) {
        for (const force of o.forces) {
          const t0 = performance.now();
          const trials = await page.evaluate((a) => window.vsDemo.pushTrials(a), {
            command: [vx, 0, 0], times: o.times, after_s: o.after,
            push: { force_n: force, angle_deg: o.angle, duration_s: o.duration, frame: "heading" } });
          const wall = (performance.now() - t0) / 1000;
          const up = trials.filter((t) => !t.fell).length;
          const late = trials.filter((t) => t.fell).map((t) => +(t.fall_time - t.t - o.duration).toFixed(2));
          rows.push({ mode, vx, force_n: force, angle_deg: o.angle, duration_s: o.duration, recovered: up,
            trials: trials.length, fall_after_push_end_s: late, wall_s: +wall.toFixed(1) });
          console.log(`${mode.padEnd(9)} vx ${vx.toFixed(1)}  ${String(force).padStart(3)} N  recovered ${up}/${trials.length}` +
            `${late.length ? `  falls ${late.join(" ")} s after the push` : ""}  (${wall.toFixed(1)} s)`);
        }
      }
    }
  } finally {
    await ctx.close();
    server.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
  if (o.write) write(o, rows, chromiumVersion);
  fs.mkdirSync(path.dirname(o.out), { recursive: true });
  fs.writeFileSync(o.out, `${JSON.stringify({ times_s: o.times, after_s: o.after, rows }, null, 1)}\n`);
  console.log(`wrote ${o.out}`);
}

main().catch((e) => {
  console.error(`web/test/push_sweep.mjs: ${e?.stack ?? e}`);
  process.exit(1);
});
