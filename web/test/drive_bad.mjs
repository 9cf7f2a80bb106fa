// Malformed inputs for drive.mjs, served by rewriting the page's requests (nothing on disk changes): each
// must end in a message on the page naming the file and the field. `fresh`: open the page with it (the
// start-up path); otherwise load it with vsDemo.load on a page already running another mode. `stuck`: a
// file every mode needs, so no other mode can load after it.

import fs from "node:fs";
import path from "node:path";
import { pathToFileURL } from "node:url";

export function badInputs(dist) {
  const read = (p) => fs.readFileSync(path.join(dist, p));
  const json = (p) => JSON.parse(read(p));
  const pls = json("export/PLS/deploy.json"), p20 = json("export/P20/deploy.json"), man = json("manifest.json");
  const without = (obj, key) => Object.fromEntries(Object.entries(obj).filter(([k]) => k !== key));
  const tracking = read("tables/tracking.csv").toString().replace(",ours_sd,", ",sd,");
  return {
    missing_policy: { fresh: true, mode: "PLS", routes: { "export/PLS/policy.onnx": null } },
    other_model: { fresh: true, stuck: true, mode: "PLS", routes: { "assets/go2.xml": Buffer.concat([read("assets/go2.xml"), Buffer.from("<!-- edited -->\n")]) } },
    bad_manifest: { fresh: true, stuck: true, mode: "PLS", routes: { "manifest.json": { ...man, pushes: without(man.pushes, "default") } } },
    bad_table: { fresh: true, stuck: true, mode: "PLS", routes: { "tables/tracking.csv": Buffer.from(tracking) } },
    missing_deploy: { mode: "PLS", routes: { "export/PLS/deploy.json": null } },
    not_json: { mode: "PLS", routes: { "export/PLS/deploy.json": Buffer.from('{"format": "vs_paper.deploy/2", ') } },
    wrong_sha256: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, policy_sha256: "0".repeat(64) } } },
    // P20's network (48 -> 12) behind PLS's deploy.json (52 -> 16), its checksum made to match
    mixed_export: { mode: "PLS", routes: { "export/PLS/policy.onnx": read("export/P20/policy.onnx"),
      "export/PLS/deploy.json": { ...pls, policy_sha256: p20.policy_sha256 } } },
    wrong_action_size: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, action: { ...pls.action, size: 12 } } } },
    no_kp_range: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, action: { ...pls.action,
      stiffness: without(pls.action.stiffness, "kp_range") } } } },
    empty_command_limits: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, command_limits: {} } } },
    short_start: { mode: "PLS", routes: { "export/PLS/deploy.json": { ...pls, start: { ...pls.start, sim_qpos: pls.start.sim_qpos.slice(0, 7) } } } },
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
  if (s) delete s.qpos;
  return { ...r, state: s };
}, mode);

/** Run every case; `page` is a page already running, `pageState` reads what a visitor sees. */
export async function runBad(ctx, base, dist, page, pageState, viewport, shot) {
  const res = {};
  for (const [name, c] of Object.entries(badInputs(dist))) {
    let p = page;
    const errors = [];
    if (c.fresh) {
      p = await ctx.newPage();
      await addRoutes(p, base, c.routes);
      p.on("pageerror", (e) => errors.push(`pageerror: ${e.message}`));
      await p.setViewportSize(viewport);
      await p.goto(`${base}/index.html?mode=${c.mode}`);
      await p.waitForFunction(() => window.vsDemo?.ready !== undefined);
      await p.evaluate(() => window.vsDemo.ready);
    } else {
      await p.evaluate(() => window.vsDemo.load("P50"));
      await addRoutes(p, base, c.routes);
      await p.evaluate((m) => window.vsDemo.load(m), c.mode);
    }
    const st = await pageState(p);
    st.numbers_mode = await p.$eval("#mode-note", (e) => e.textContent);
    if (name === "no_kp_range") await p.screenshot({ path: shot(`bad_${name}.png`) });  // one, to see how it looks
    await p.unrouteAll();
    const recover = c.stuck ? null : await recoverWith(p, "P50");
    res[name] = { ...st, page_errors: errors, recover };
    if (c.fresh) await p.close();
  }
  return res;
}

/** The page opened from disk, and with modes, scenarios and qualities it does not have. */
export async function fallbacks(ctx, base, dist, pageState, viewport) {
  const out = {};
  const open = async (url) => {
    const p = await ctx.newPage();
    const errors = [];
    p.on("pageerror", (e) => errors.push(e.message));
    await p.setViewportSize(viewport);
    await p.goto(url);
    return [p, errors];
  };
  const [f] = await open(pathToFileURL(path.join(dist, "index.html")).href);
  await f.waitForTimeout(1500);
  out.file = { error_box: await f.$eval("#error", (e) => (e.hidden ? null : e.textContent)),
    overlay: await f.$eval("#overlay", (e) => (e.hidden ? null : e.textContent)), status: await f.$eval("#status", (e) => e.dataset.kind) };
  await f.close();
  const [p, errors] = await open(`${base}/index.html?mode=NOPE&scenario=moon&quality=ultra&paused=1`);
  await p.waitForFunction(() => window.vsDemo?.ready !== undefined);
  await p.evaluate(() => window.vsDemo.ready);
  out.unknown = { ...(await pageState(p)), notice_box: await p.$eval("#notice", (e) => (e.hidden ? null : e.textContent)),
    select: await p.$eval("#mode", (e) => e.value), page_errors: errors };
  await p.close();
  if (JSON.parse(fs.readFileSync(path.join(dist, "manifest.json"))).meshes) {  // a broken mesh file: the spheres, a notice
    const [m, errs] = await open(`${base}/index.html?paused=1`);
    await m.route(`${base}/assets/go2_meshes.bin*`, (r) => r.fulfill({ status: 200, body: Buffer.from("\x05\x00\x00\x00{nope") }));
    await m.reload();
    await m.waitForFunction(() => window.vsDemo?.ready !== undefined);
    await m.evaluate(() => window.vsDemo.ready);
    out.bad_meshes = { ...(await pageState(m)), notice_box: await m.$eval("#notice", (e) => (e.hidden ? null : e.textContent)),
      page_errors: errs };
    await m.close();
  }
  return out;
}
