// What the side panels and the overlay show, written into index.html's elements: the fell / recovered
// indicator, the Kp bars, the mode's stiffness rule, the paper's numbers and ours, the error message.

import { modeRows } from "./tables.js";

const $ = (id) => document.getElementById(id);

/**
 * The indicator, [kind, text]: "fell" once fallen; "pushed" while a push acts and for `recoverS` after it;
 * then "recovered"; "walking" before any push. `k` control ticks so far, `dt` [s] per tick, `push`
 * {info, sched} while one acts, `lastPush` {force_n, t, endTick} after it.
 */
export function indicator({ k, dt, fell, fallTime, push, lastPush }, recoverS) {
  if (fell) return ["fell", `fell at t = ${fallTime.toFixed(2)} s — press Reset (R)`];
  const p = push?.info ?? lastPush;
  if (!p) return ["walking", "walking"];
  const what = `${p.force_n} N push at t = ${p.t.toFixed(2)} s`;
  if (push) return ["pushed", `pushing: ${what}`];
  if (lastPush.endTick + Math.round(recoverS / dt) > k) return ["pushed", `recovering from the ${what}…`];
  return ["recovered", `recovered from the ${what}`];
}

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

/** One bar per joint, grouped by leg; bar j (data-index) is joint j of deploy.json joint_order. */
export function buildKpBars(jointOrder, axisMax) {
  const box = $("kp");
  box.innerHTML = "";
  for (const leg of [...new Set(jointOrder.map((n) => n.split("_")[0]))]) {
    const col = document.createElement("div");
    col.className = "kp-leg";
    col.innerHTML = `<div class="leg-name">${leg}</div>`;
    jointOrder.forEach((n, j) => {
      if (!n.startsWith(`${leg}_`)) return;
      const bar = document.createElement("div");
      bar.className = "kp-bar";
      Object.assign(bar.dataset, { joint: n, index: j });
      bar.innerHTML = `<span class="jn">${n.split("_")[1]}</span><span class="track"><span class="fill"></span></span><span class="val">–</span>`;
      col.appendChild(bar);
    });
    box.appendChild(col);
  }
  $("kp-axis").textContent = `0 – ${axisMax} N·m/rad`;
}

/** `kp` [12] in joint_order (N·m/rad), or null for none yet. */
export function updateKpBars(kp, axisMax) {
  document.querySelectorAll(".kp-bar").forEach((el) => {
    const v = kp ? kp[Number(el.dataset.index)] : NaN;
    el.querySelector(".fill").style.width = `${Number.isFinite(v) ? Math.min(100, (100 * v) / axisMax) : 0}%`;
    el.querySelector(".val").textContent = Number.isFinite(v) ? v.toFixed(1) : "–";
  });
}

/** The mode's network sizes and stiffness rule, in deploy.json's own words; `cfg` null: nothing loaded. */
export function modeNote(mode, cfg) {
  if (!cfg) {
    $("mode-note").textContent = `${mode}: no export loaded.`;
    $("kp").innerHTML = "";
    return;
  }
  const st = cfg.action.stiffness;
  const rule = st.kind === "fixed" ? `fixed gains: Kp = ${st.kp} N·m/rad, Kd = ${st.kd} N·m·s/rad` : `${st.formula}; ${st.kd_rule}`;
  $("mode-note").textContent = `${cfg.observation.blind ? "blind policy (no base-velocity input). " : ""}` +
    `Action ${cfg.action.size}, observation ${cfg.observation.size}. Stiffness: ${rule}.`;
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
