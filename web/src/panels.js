// What the side panels and the overlay show, written into index.html's elements: the status box (its
// text comes from robot.js), the mode's stiffness rule, the paper's numbers and ours, the error message and the notice.

import { modeRows } from "./tables.js";

const $ = (id) => document.getElementById(id);

export function setStatus(kind, text) {
  const el = $("status");
  el.dataset.kind = kind;
  el.textContent = text;
}

/** The error box and the overlay on the canvas; `null` hides both. */
export function showError(msg) {
  $("error").textContent = msg ?? "";
  $("error").hidden = msg === null;
  $("overlay").textContent = msg === null ? "" : `Not running: ${msg}`;
  $("overlay").hidden = msg === null;
  if (msg !== null) setStatus("error", "not running: see the message above");
}

/** A notice that is not an error (a fallback the page took): `null` hides it. */
export function showNotice(msg) {
  $("notice").textContent = msg ?? "";
  $("notice").hidden = msg === null;
}

/** The mode's network sizes and stiffness rule, in deploy.json's own words; `cfg` null: nothing loaded. */
export function modeNote(mode, cfg) {
  if (!cfg) {
    $("mode-note").textContent = `${mode}: no export loaded.`;
    $("kp").innerHTML = "";
    $("kp-legend").innerHTML = "";
    $("kp-filter").hidden = true;
    return;
  }
  const st = cfg.action.stiffness;
  const rule = st.kind === "fixed" ? `fixed gains: Kp = ${st.kp} N·m/rad, Kd = ${st.kd} N·m·s/rad` : `${st.formula}; ${st.kd_rule}`;
  $("mode-note").textContent = `${cfg.observation.blind ? "blind policy (no base-velocity input). " : ""}` +
    `Action ${cfg.action.size}, observation ${cfg.observation.size}. Stiffness: ${rule}. ${slowNote(cfg)}`;
}

/** What the export's slow-command check found (deploy.json slow_check, command_deadband), in one or two sentences. */
export function slowNote(cfg) {
  const chk = cfg.slow_check, band = cfg.command_deadband;
  if (!chk) return "This export has no slow-command check: slow commands are sent as given.";
  const runs = `${chk.runs} runs (standing, walking at 0.05–0.5 m/s, turning, command changes; simulation, 15 s each)`;
  if (chk.passes) return `Slow-command check: no fall in its ${runs}.`;
  const fell = chk.fell.slice(0, 3).join("; ") + (chk.fell.length > 3 ? "; …" : "");
  const bands = [band.speed_mps !== null ? `walking below ${band.speed_mps} m/s` : null,
    band.yaw_rate !== null ? `turning below ${band.yaw_rate} rad/s` : null].filter(Boolean);
  return `Slow-command check: ${chk.falls} of its ${runs} fell (${fell})` +
    (chk.standing_fell ? ", standing among them" : "") +
    (bands.length ? `; here ${bands.join(" and ")} is sent as standing.` : "; no slow speed was shown safe.");
}

/** One small table per section (tracking, push success, CoT, sim2sim) for `mode`, and where the numbers come from. */
export function renderNumbers(tables, mode, manifest) {
  const { rows, inPaper } = modeRows(tables, mode);
  const box = $("numbers");
  box.innerHTML = "";
  const bySection = new Map();
  for (const r of rows) bySection.set(r.section, [...(bySection.get(r.section) ?? []), r]);
  for (const [section, list] of bySection) {
    const t = document.createElement("table");
    t.dataset.section = section;
    t.createCaption().textContent = section;
    const h = t.createTHead().insertRow();
    for (const v of ["", "paper", "ours"]) h.appendChild(document.createElement("th")).textContent = v;
    const tb = t.createTBody();
    for (const r of list) {
      const tr = tb.insertRow();
      tr.title = r.note;
      for (const v of [r.what, r.paper, r.ours]) tr.insertCell().textContent = v;
    }
    box.appendChild(t);
  }
  const prov = manifest.tables_provenance;
  $("numbers-note").textContent = (inPaper ? "" : `${mode} is not in the paper (ours only). `) +
    `Ours, from figures/tables/: ${manifest.tables.filter((t) => prov[t]).map((t) => `${t}: ${prov[t]}`).join("; ")}.`;
}

/** What the default and the paper's push are, why, and what `mode` did with them (web/pushes.json). */
export function pushNote(pushes, mode) {
  const { default: d, paper: p } = pushes;
  const dir = (a) => ({ 90: "toward its left", "-90": "toward its right", 0: "forward", 180: "backward", 225: "backward and to its right" }[a] ?? `at ${a}°`);
  const here = (x) => x.measured.filter((r) => r.mode === mode);
  const fmt = (rows) => rows.map((r) => `${r.recovered}/${r.trials} at ${r.vx} m/s`).join(", ");
  const dm = here(d), pm = here(p);
  $("push-note").textContent = `Default: ${d.force_n} N ${dir(d.angle_deg)} for ${d.duration_s} s, the largest push of ` +
    `${d.sweep.map((s) => s.force_n).join(", ")} N that every variable-stiffness export (${d.modes.join(", ")}; seed 0) ` +
    `survived at ≥ 9 of ${d.times_s.length} push times, at ${d.speeds_mps.join(" and ")} m/s, on this page's physics` +
    `${dm.length ? ` (${mode}: ${fmt(dm)})` : ""}. "Paper's push": ${p.force_n} N ${dir(p.angle_deg)} for ` +
    `${p.duration_s} s, from the paper's stiffness figure${pm.length ? ` (${mode}: ${fmt(pm)})` : ""}. ` +
    `Directions relative to the robot's heading: 0° forward, 90° toward its left; the force acts on the trunk's centre of mass.`;
}
