// The page as a visitor uses it, for drive.mjs: keys after a mouse mode change, the push form refusing bad
// values, the layout at three screen sizes (element boxes and screenshots), the Kp bars and plot, the
// camera limits and reset, the quality levels. Each function returns what it saw; tests/test_web.py judges.

import path from "node:path";
import { visitorPushes } from "./drive_push.mjs";

export const SIZES = [[390, 844], [1000, 700], [1400, 980]];

const state = (page) => page.evaluate(() => {
  const s = window.vsDemo.getState();
  delete s.qpos;
  return s;
});

/** Pick IJS with the mouse (the select keeps the focus), then press keys on the select, a slider, a button, a field. */
export async function keysAfterMouse(page) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  await page.selectOption("#mode", "IJS");  // a mouse pick: input + change events
  await page.waitForFunction(() => window.vsDemo.getState().mode === "IJS" && window.vsDemo.getState().ready);
  await page.focus("#mode");  // the worst case: focus still on the select, as after a real mouse pick
  const out = { picked: await state(page) };
  await page.keyboard.press("x");
  for (const k of ["ArrowUp", "ArrowUp", "w"]) await page.keyboard.press(k);
  out.on_select = { ...(await state(page)), focus: await page.evaluate(() => document.activeElement?.id ?? null),
    select_value: await page.$eval("#mode", (e) => e.value) };
  await page.focus("#cmd-yaw");
  await page.keyboard.press("ArrowLeft");  // +0.1 rad/s yaw, not the slider's own step
  await page.keyboard.press("ArrowLeft");
  out.on_slider = await state(page);
  await page.evaluate(() => window.vsDemo.step(50));
  await page.focus("#reset");
  const before = await state(page);
  await page.keyboard.press(" ");  // Space on the Reset button: a push, not a reset
  out.on_button = { before_ticks: before.ticks, ...(await state(page)) };
  await page.evaluate(() => window.vsDemo.step(10));
  await page.focus("#push-force");
  await page.keyboard.press("s");  // typing into a number field: no command change
  out.in_field = await state(page);
  await page.keyboard.press("Escape");  // leaves the field; S then slows down
  await page.keyboard.press("s");
  out.after_escape = { ...(await state(page)), focus: await page.evaluate(() => document.activeElement?.id || null) };
  return out;
}

/** The command deadband: PJS (seed 0 fell at 0.1 m/s in its slow-command check) given one W (0.1 m/s) stands
 * and the note under the sliders says why; a second W (0.2 m/s) walks again. */
export async function deadband(page) {
  await page.evaluate(() => window.vsDemo.load("PJS"));
  await page.evaluate(() => document.activeElement?.blur());  // keys, not typing into a field
  await page.keyboard.press("x");
  await page.keyboard.press("w");
  const held = await state(page);
  const x0 = await page.evaluate(() => window.vsDemo.getState().qpos[0]);
  const x1 = (await page.evaluate(() => window.vsDemo.step(100))).qpos[0];  // 2 s of the held command
  const note = await page.$eval("#drive-note", (e) => ({ hidden: e.hidden, text: e.textContent, height: e.getBoundingClientRect().height }));
  const clock = await page.$eval("#clock", (e) => e.textContent);
  await page.keyboard.press("w");
  const walking = await state(page);
  await page.keyboard.press("x");
  return { held, note, clock, moved_m: x1 - x0, walking, mode_note: await page.$eval("#mode-note", (e) => e.textContent) };
}

/** The push form with bad values: each refused with a message naming the field; a good one pushes. */
export async function pushForm(page) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  const out = {};
  const cases = { negative_force: ["#push-force", "-50"], zero_duration: ["#push-duration", "0"], empty_angle: ["#push-angle", ""],
    huge_force: ["#push-force", "5000"] };
  for (const [name, [sel, v]] of Object.entries(cases)) {
    await page.evaluate(() => window.vsDemo.reset());
    await page.fill("#push-force", "120");
    await page.fill("#push-angle", "90");
    await page.fill("#push-duration", "0.1");
    await page.fill(sel, v);
    await page.click("#push-btn");
    out[name] = { ...(await state(page)), message: await page.$eval("#push-error", (e) => (e.hidden ? null : e.textContent)),
      invalid: await page.$eval(sel, (e) => e.getAttribute("aria-invalid")) };
  }
  await page.fill("#push-duration", "0.1");
  await page.fill("#push-force", "120");
  await page.fill("#push-angle", "90");
  await page.click("#push-btn");
  out.good = { ...(await state(page)), message: await page.$eval("#push-error", (e) => (e.hidden ? null : e.textContent)) };
  return out;
}

/** Boxes of the page's parts (CSS px, page coordinates) and the scroll extent, for the overlap checks. */
const boxes = (page) => page.evaluate(() => {
  const box = (el) => {
    const r = el.getBoundingClientRect();
    return { x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height, visible: r.width > 0 && r.height > 0 };
  };
  const all = (sel) => [...document.querySelectorAll(sel)].map((e) => ({ id: e.id || e.dataset.joint || e.dataset.section || e.tagName, ...box(e) }));
  return {
    viewport: [innerWidth, innerHeight], scroll_width: document.documentElement.scrollWidth,
    blocks: all("header, #viewbox, #touch, #kp-section, #results, #panel, footer"),
    overlays: all("#clock, #camera-box, #status"), panel: all("#panel > section"), tables: all("#numbers table"),
    touch: all("#touch button"), notes: all("#touch > p"), tracks: all(".kp-bar .track"), plot: all("#kp-plot"), links: all("#links a"),
  };
});

/** Each screen size: the PLS page walking at 0.5 m/s through the default push; boxes and screenshots. */
export async function layouts(ctx, base, out, log) {
  const res = {};
  for (const [w, h] of SIZES) {
    const page = await ctx.newPage();
    page.on("pageerror", (e) => log.push(`pageerror: ${e.message}`));
    await page.setViewportSize({ width: w, height: h });
    // the README's two at high quality (a still picture: software WebGL's frame rate does not matter)
    await page.goto(`${base}/index.html?mode=PLS&paused=1&quality=${w === 1000 ? "auto" : "high"}`);
    await page.waitForFunction(() => window.vsDemo?.ready);
    await page.evaluate(() => window.vsDemo.ready);
    await page.evaluate(async () => {
      window.vsDemo.setCommand([0.5, 0, 0]);
      await window.vsDemo.step(150);
      window.vsDemo.push({ force_n: 120, angle_deg: 90, duration_s: 0.1 });
      await window.vsDemo.step(3);
    });
    const name = `${w}x${h}`;
    await page.screenshot({ path: path.join(out, `layout_${name}.png`), fullPage: true });
    await page.screenshot({ path: path.join(out, `screen_${name}.png`) });  // what shows without scrolling
    res[name] = await boxes(page);
    // what a visitor tries, drawn at low quality: software WebGL takes up to a second a frame at high
    await page.evaluate(() => window.vsDemo.quality("low"));
    res[name].visitor = await visitorPushes(page);
    await page.close();
  }
  return res;
}

/** Kp bars and the Kp-over-time plot: PLS through a push, P20 (fixed 20 = the floor). */
export async function kpReadout(page) {
  const read = () => page.evaluate(() => ({
    ...window.vsDemo.getState(), qpos: null,
    bars: [...document.querySelectorAll(".kp-bar")].map((b) => ({ index: Number(b.dataset.index), frac: Number(b.dataset.frac),
      at_floor: b.dataset.atFloor === "true", text: b.querySelector(".val").textContent, floor_mark: !!b.querySelector(".floor") })),
    axis: document.getElementById("kp-axis").textContent, legend: document.getElementById("kp-legend").textContent,
  }));
  const out = {};
  for (const mode of ["PLS", "HJLS", "P20", "IJS"]) {
    await page.evaluate((m) => window.vsDemo.load(m), mode);
    await page.evaluate(async () => {
      window.vsDemo.setCommand([0.5, 0, 0]);
      await window.vsDemo.step(100);
      window.vsDemo.push({ force_n: 120, angle_deg: 90, duration_s: 0.1 });
      await window.vsDemo.step(60);
    });
    out[mode] = await read();
  }
  // IJS sets each joint on its own: one joint type at a time, picked with the buttons over the plot
  out.IJS.filter = await page.$$eval("#kp-filter button", (bs) => bs.map((b) => [b.textContent, b.getAttribute("aria-pressed")]));
  await page.click("#kp-filter button[data-type=thigh]");
  out.IJS.thigh = { plot: (await page.evaluate(() => window.vsDemo.getState().plot)).shown,
    legend: await page.$eval("#kp-legend", (e) => e.textContent) };
  await page.evaluate(() => window.vsDemo.load("PLS"));
  out.PLS.filter_hidden = await page.$eval("#kp-filter", (e) => e.hidden);
  return out;
}

/** Orbit the camera as far under the floor as a drag goes, zoom far out, then the reset key and button. */
export async function camera(page) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  const box = await page.$eval("#view", (e) => { const r = e.getBoundingClientRect(); return { x: r.left, y: r.top, w: r.width, h: r.height }; });
  const cx = box.x + box.w / 2, cy = box.y + box.h / 2;
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  await page.mouse.move(cx, box.y + 5, { steps: 8 });  // drag up: the camera swings down, toward the floor
  await page.mouse.move(cx, box.y + 5 - 400, { steps: 8 });
  await page.mouse.up();
  const afterDrag = (await state(page)).view;
  await page.mouse.move(cx, cy);
  for (let i = 0; i < 40; i++) await page.mouse.wheel(0, 400);
  await page.evaluate(() => window.vsDemo.step(1));
  const zoomed = await page.evaluate(() => window.vsDemo.getState().view);
  await page.click("#view");
  await page.keyboard.press("c");
  const reset = (await state(page)).view;
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  await page.mouse.move(cx + 200, cy, { steps: 5 });
  await page.mouse.up();
  await page.click("#cam-reset");
  const button = (await state(page)).view;
  return { after_drag: afterDrag, zoomed, reset, button, hint: await page.$eval("#cam-hint", (e) => e.textContent) };
}

/** Each quality level's renderer settings, "auto" on this (software) renderer, and the rate shown while running. */
export async function quality(page) {
  const out = {};
  for (const q of ["low", "medium", "high", "auto"]) out[q] = await page.evaluate((x) => window.vsDemo.quality(x), q);
  await page.evaluate(() => window.vsDemo.load("PLS"));
  await page.evaluate(() => window.vsDemo.resume());
  await page.waitForTimeout(2500);
  out.clock = await page.$eval("#clock", (e) => e.textContent);
  out.running = await state(page);
  // chosen by hand, a level too slow for this machine is said so beside the clock
  await page.evaluate(() => window.vsDemo.quality("high"));
  // the rate is measured over about 1 s of frames, and a frame at high can take seconds here
  await page.waitForFunction(() => window.vsDemo.getState().rate_warning, null, { timeout: 15_000 }).catch(() => null);
  out.manual_high = await state(page);
  // "auto" started at high steps down until it keeps up (or says it cannot)
  await page.evaluate(() => window.vsDemo.quality("auto", "high"));
  await page.waitForFunction(() => window.vsDemo.getState().view.quality === "low", null, { timeout: 20_000 }).catch(() => null);
  await page.waitForTimeout(2500);  // a rate measured at low
  out.auto_from_high = { ...(await state(page)), option: await page.$eval("#quality", (e) => e.options[0].textContent) };
  await page.evaluate(() => window.vsDemo.pause());
  await page.evaluate(() => window.vsDemo.quality("auto"));
  return out;
}
