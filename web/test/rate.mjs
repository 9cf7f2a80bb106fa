// How fast does the page run in real time at each quality level? Opens the built page in headless Chromium
// (its WebGL is software: SwiftShader, no GPU), lets each level run, and reports the page's own rate
// (simulated seconds per wall second, frames per second) as its clock shows it. The page's default quality
// (src/main.js DEFAULT_QUALITY) is the best level that kept >= 1x real time here.
//
//   node web/test/rate.mjs --dist web/dist [--levels low,medium,high] [--looks meshes,spheres]
//        [--sizes 1400x980,390x844] [--seconds 6] [--out rate.json]

import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";
import { serve } from "../serve.mjs";

const FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"];

const a = process.argv.slice(2);
const get = (k, d) => (a.includes(k) ? a[a.indexOf(k) + 1] : d);
const dist = path.resolve(get("--dist", "web/dist"));
const levels = get("--levels", "low,medium,high").split(",");
const sizes = get("--sizes", "1400x980,390x844").split(",").map((s) => s.split("x").map(Number));
const seconds = Number(get("--seconds", "6"));
const looks = get("--looks", "meshes,spheres").split(",");

const server = await serve(dist, 0);
const base = `http://127.0.0.1:${server.address().port}`;
const profile = fs.mkdtempSync(path.join(os.tmpdir(), "vs-paper-rate-"));
const ctx = await chromium.launchPersistentContext(profile, { executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  headless: true, args: FLAGS });
const rows = [];
try {
  for (const [w, h] of sizes) {
    const page = await ctx.newPage();
    await page.setViewportSize({ width: w, height: h });
    await page.goto(`${base}/index.html?mode=PLS`);
    await page.waitForFunction(() => window.vsDemo?.ready);
    await page.evaluate(() => window.vsDemo.ready);
    await page.evaluate(() => window.vsDemo.setCommand([0.5, 0, 0]));
    await page.waitForTimeout(4000);  // warm up (shaders, the meshes' upload, the JIT): the first level read low without
    for (const [q, look] of levels.flatMap((l) => looks.map((k) => [l, k]))) {
      await page.evaluate((x) => window.vsDemo.look(x), look);
      const v = await page.evaluate((x) => window.vsDemo.quality(x), q);
      await page.waitForTimeout(2000);  // the rate is measured over about 1 s; let the last level's frames go
      const samples = [];
      for (let i = 0; i < seconds; i++) {
        await page.waitForTimeout(1000);
        samples.push(await page.evaluate(() => window.vsDemo.getState().speed));
      }
      const ok = samples.filter((s) => s?.factor != null);
      const mean = (k) => ok.reduce((s, x) => s + x[k], 0) / ok.length;
      rows.push({ size: `${w}x${h}`, quality: q, look: v.look, buffer: v.buffer, shadows: v.shadows, real_time: +mean("factor").toFixed(2),
        fps: +mean("fps").toFixed(1) });
      console.log(`${w}x${h} ${q.padEnd(6)} ${v.look.padEnd(7)} buffer ${v.buffer.join("x")} shadows ${v.shadows ? "on " : "off"}: ` +
        `${mean("factor").toFixed(2)}x real time, ${mean("fps").toFixed(1)} fps`);
    }
    await page.close();
  }
} finally {
  await ctx.close();
  server.close();
  fs.rmSync(profile, { recursive: true, force: true });
}
if (get("--out", null)) fs.writeFileSync(get("--out"), `${JSON.stringify(rows, null, 1)}\n`);
