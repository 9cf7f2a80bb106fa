// What a first visitor tries, for drive.mjs: tapping ▲ from standstill in every mode, walking far (the floor
// must not end, on flat and rough ground), the push arrow, and at each screen size the pushes a visitor
// wants: a refused push and a held command said beside their buttons, dragging the robot to push it, two
// modes side by side taking the same push, and "10 pushes". Each function returns what it saw;
// tests/test_web_ui.py judges.

const state = (page) => page.evaluate(() => {
  const s = window.vsDemo.getState();
  s.x = s.qpos?.[0] ?? null;
  delete s.qpos;
  delete s.load_log;
  return s;
});
const step = (page, n) => page.evaluate((k) => window.vsDemo.step(k).then(() => null), n);
const box = (page, sel) => page.$eval(sel, (e) => {
  const r = e.getBoundingClientRect();
  return { x: r.left, y: r.top, w: r.width, h: r.height, visible: !e.hidden && r.width > 0 && r.height > 0, text: e.textContent };
});

/** Item 1: in every mode, from standstill, one ▲ (0.1 m/s) for 5 s; then ▲ until the robot is sent a walk, 4 s. */
export async function slowTaps(page, modes) {
  const out = {};
  for (const mode of modes) {
    await page.evaluate((m) => window.vsDemo.load(m), mode);
    await page.evaluate(() => document.activeElement?.blur());
    await page.click("#stop-cmd");
    await page.click("#pad-fwd");
    const first = await state(page);
    await step(page, 250);
    const afterFirst = await state(page);
    let taps = 1;
    while ((await state(page)).command_sent[0] === 0 && taps < 8) {
      await page.click("#pad-fwd");
      taps++;
    }
    const walking = await state(page);
    await step(page, 200);
    out[mode] = { first, after_first: afterFirst, taps, walking, after_walk: await state(page) };
    await page.click("#stop-cmd");
  }
  return out;
}

/** 30 s at 1 m/s on the flat floor (≈ 30 m: the old floor ended at 20 m), then the view's floor and a picture. */
export async function farWalk(page, shot) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  await page.evaluate(() => window.vsDemo.scenario("flat"));
  await page.evaluate(() => window.vsDemo.setCommand([1, 0, 0]));
  await step(page, 1500);
  const s = await state(page);
  await page.locator("#view").screenshot({ path: shot("far_walk.png") });
  await page.evaluate(() => window.vsDemo.setCommand([0, 0, 0]));
  return s;
}

/**
 * Rough ground, 24 s at 0.5 m/s, HJLS (PLS falls on it at 6.4 m after 17 s; P50, HJLS, IJS and PJS walked
 * the 24 s, in the page's physics): past the 7 m patch sim2sim lays, steps around the robot and feet on them.
 */
export async function roughWalk(page, shot) {
  await page.evaluate(() => window.vsDemo.load("HJLS"));
  await page.evaluate(() => window.vsDemo.scenario("rough"));
  await page.evaluate(() => window.vsDemo.setCommand([0.5, 0, 0]));
  const samples = [];
  for (let i = 0; i < 48; i++) {
    await step(page, 25);
    samples.push(await page.evaluate(() => ({ ...window.vsDemo.terrain(), fell: window.vsDemo.getState().fell })));
  }
  await page.locator("#view").screenshot({ path: shot("rough_far.png") });
  await page.evaluate(() => window.vsDemo.setCommand([0, 0, 0]));
  await page.evaluate(() => window.vsDemo.scenario("flat"));
  return samples;
}

/** The push arrow for 120 N and for 240 N (standing PLS), a picture of the first at the page's quality. */
export async function arrow(page, shot) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  const out = {};
  for (const f of [120, 240]) {
    await page.evaluate(() => window.vsDemo.reset());
    await step(page, 50);
    await page.evaluate((n) => window.vsDemo.push({ force_n: n, angle_deg: 90, duration_s: 0.1 }), f);
    await step(page, 2);
    out[f] = (await state(page)).view;
    if (f === 120) await page.locator("#view").screenshot({ path: shot("arrow_120.png") });
  }
  return out;
}

/** Press on the trunk, pull 40 px then 80 px to the right (a tick after each), let go, and recover. */
async function dragPush(page) {
  await page.evaluate(() => window.vsDemo.reset());
  await step(page, 25);
  await page.locator("#view").scrollIntoViewIfNeeded();  // a phone scrolled down to the buttons: back to the robot
  const [x, y] = await page.evaluate(() => window.vsDemo.trunkOnScreen(0));
  const before = (await state(page)).view;
  await page.mouse.move(x, y);
  await page.mouse.down();
  const pulled = [];
  for (const dx of [40, 80]) {
    await page.mouse.move(x + dx, y, { steps: 2 });
    await step(page, 1);
    pulled.push(await state(page));
  }
  await page.mouse.up();
  await step(page, 1);
  const released = await state(page);
  await step(page, 160);
  return { at: [x, y], before, pulled, released, after: await state(page) };
}

/** A refused push and a held command: the message beside its button, on screen. */
async function messages(page) {
  await page.evaluate(() => window.vsDemo.reset());  // standing, the push before the screenshot gone
  await page.fill("#push-force", "0");
  await page.click("#push-btn");
  const refused = { msg: await box(page, "#push-msg"), button: await box(page, "#push-btn"), state: await state(page) };
  await page.fill("#push-force", "120");
  await page.evaluate(() => document.activeElement?.blur());
  await page.click("#stop-cmd");
  await page.click("#pad-fwd");  // 0.1 m/s: below PLS's band
  const held = { note: await box(page, "#drive-note"), button: await box(page, "#pad-fwd"), state: await state(page) };
  await page.click("#stop-cmd");
  return { refused, held };
}

/** Two modes side by side: P20 beside PLS, both pushed by the Push button; then "none". */
async function sideBySide(page) {
  await page.evaluate(() => window.vsDemo.twin("P20"));
  await step(page, 100);
  await page.click("#push-btn");
  await step(page, 3);
  await page.locator("#view").scrollIntoViewIfNeeded();
  const pushed = { ...(await state(page)), tags: await page.$$eval("#tags .tag", (es) => es.map((e) => {
    const r = e.getBoundingClientRect();
    return { x: r.left, y: r.top, w: r.width, h: r.height, text: e.textContent };
  })), view: await box(page, "#view") };
  await step(page, 200);
  const after = await state(page);
  await page.evaluate(() => window.vsDemo.twin("none"));
  return { pushed, after };
}

/** The 10 pushes button: it starts the protocol; after one trial the line says so; the button stops it. */
async function tenPushesButton(page) {
  await page.click("#ten-push");
  const started = await state(page);
  await step(page, 260);
  const one = { ...(await state(page)), line: await box(page, "#protocol-line"), button: await box(page, "#ten-push") };
  await page.click("#ten-push");
  return { started, one, stopped: await state(page) };
}

/** At one screen size (the page already showing PLS): each of the above. */
export async function visitorPushes(page) {
  return { messages: await messages(page), drag: await dragPush(page), side_by_side: await sideBySide(page),
    ten_pushes: await tenPushesButton(page) };
}

/** "10 pushes" run to the end, P20 beside PLS (seed 7): ten trials, the same pushes for both. */
export async function tenPushesFull(page) {
  await page.evaluate(() => window.vsDemo.load("PLS"));
  await page.evaluate(() => window.vsDemo.twin("P20"));
  const started = await page.evaluate(() => window.vsDemo.tenPushes(7));
  let s = await state(page), n = 0;
  for (; s.protocol_running && n < 3000; n += 100) {
    await step(page, 100);
    s = await state(page);
  }
  await page.evaluate(() => window.vsDemo.twin("none"));
  return { started, end: s, ticks: n };
}
