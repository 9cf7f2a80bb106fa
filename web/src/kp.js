// The stiffness you can read: Kp bars per joint on the exports' Kp range (the floor marked, so "at the
// minimum" and "a little above it" look different) and a scrolling Kp-over-time plot with one line per
// stiffness group of the mode, pushes shaded: the paper's stiffness-during-a-push figure, live.

const $ = (id) => document.getElementById(id);
const LEG_COLORS = { FR: "#1c7ed6", FL: "#e8590c", RR: "#2b8a3e", RL: "#ae3ec9" };
const TYPE_COLORS = { hip: "#364fc7", thigh: "#c2255c", calf: "#087f5b" };
const TYPE_DASH = { hip: [], thigh: [6, 3], calf: [2, 3] };
export const PLOT_SECONDS = 6;  // [s] of history on the plot

/**
 * The mode's plot groups: [{name, joints [indices into joint_order], color, dash}], from deploy.json's
 * stiffness membership (each group's line is the mean Kp of the joints it sets); one group for fixed gains.
 */
export function plotGroups(cfg) {
  const st = cfg.action.stiffness;
  if (st.kind === "fixed") return [{ name: "all joints", joints: [...Array(12).keys()], color: "#1c7ed6", dash: [] }];
  return st.membership.map((row, g) => {
    const name = st.group_names?.[g] ?? `group ${g}`;
    const [leg, type] = name.includes("_") ? name.split("_") : (name in TYPE_COLORS ? [null, name] : [name, null]);
    return { name, joints: row.flatMap((w, j) => (w ? [j] : [])), color: LEG_COLORS[leg] ?? TYPE_COLORS[type] ?? "#495057",
      dash: leg && type ? TYPE_DASH[type] : type ? TYPE_DASH[type] : [] };
  });
}

/** One bar per joint, grouped by leg; bar j (data-index) is joint j of deploy.json joint_order. */
export function buildKpBars(jointOrder, [lo, hi], nominal = null) {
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
      const nom = nominal === null ? "" : `<span class="nominal" style="left:${(100 * (nominal - lo)) / (hi - lo)}%"></span>`;
      bar.innerHTML = `<span class="jn">${n.split("_")[1]}</span><span class="track"><span class="fill"></span>` +
        `<span class="floor" title="the floor of the Kp range, ${lo} N·m/rad"></span>${nom}</span><span class="val">–</span>`;
      col.appendChild(bar);
    });
    box.appendChild(col);
  }
  $("kp-axis").textContent = `bars from the floor ${lo} (red mark) to ${hi} N·m/rad${nominal === null ? "" : `; grey tick: ${nominal}, the mode's p_gain`}`;
}

/** `kp` [12] in joint_order (N·m/rad), or null for none yet; bars span [lo, hi]. */
export function updateKpBars(kp, [lo, hi]) {
  document.querySelectorAll(".kp-bar").forEach((el) => {
    const v = kp ? kp[Number(el.dataset.index)] : NaN;
    const frac = Number.isFinite(v) ? Math.min(1, Math.max(0, (v - lo) / (hi - lo))) : 0;
    el.querySelector(".fill").style.width = `${100 * frac}%`;
    el.dataset.frac = frac.toFixed(4);
    el.dataset.atFloor = String(Number.isFinite(v) && v <= lo + 1e-3);
    el.querySelector(".val").textContent = Number.isFinite(v) ? v.toFixed(1) : "–";
  });
}

/**
 * The joint types to show one at a time, where the mode sets each joint on its own (IJS: "FR_hip", ...):
 * twelve lines in four leg colours cannot be told apart, four of one type can. Null: every line at once.
 */
export function jointTypes(groups) {
  const types = [...new Set(groups.map((g) => g.name.split("_")[1]))];
  return groups.length > 4 && groups.every((g) => g.name.includes("_")) ? types : null;
}

/** The scrolling plot: call push(t, kp, pushing) each control tick, draw() each frame. */
export class KpPlot {
  constructor(canvas, groups, [lo, hi], dt) {
    Object.assign(this, { canvas, groups, lo, hi, dt, rows: [] });
    this.max = Math.round(PLOT_SECONDS / dt);
    this.types = jointTypes(groups);
    const box = $("kp-filter");
    box.innerHTML = "";
    box.hidden = !this.types;
    if (this.types) {
      box.append("Show: ");
      for (const t of this.types) {
        const b = box.appendChild(document.createElement("button"));
        Object.assign(b, { type: "button", textContent: t, title: `Kp of each leg's ${t} joint` });
        b.dataset.type = t;
        b.addEventListener("click", () => this.show(t));
      }
    }
    this.show(this.types?.[0] ?? null);
  }

  /** Show the lines of joint type `type` only (null: all); the legend lists what is drawn. */
  show(type) {
    this.type = type;
    this.shown = this.groups.map((g) => !type || g.name.endsWith(`_${type}`));
    for (const b of $("kp-filter").querySelectorAll("button")) b.setAttribute("aria-pressed", String(b.dataset.type === type));
    $("kp-legend").innerHTML = this.groups.filter((_, i) => this.shown[i]).map((g) => `<span><i style="background:${g.color}"></i>${g.name}</span>`).join("") +
      `<span><i style="background:rgba(230,119,0,0.35);height:10px"></i>push</span>`;
    this.draw();
  }

  clear() {
    this.rows = [];
  }

  /** One tick: `t` [s], `kp` [12] or null (fallen: no Kp line), `pushing` bool. */
  push(t, kp, pushing) {
    const vals = kp ? this.groups.map((g) => g.joints.reduce((a, j) => a + kp[j], 0) / g.joints.length) : null;
    this.rows.push({ t, vals, pushing });
    if (this.rows.length > this.max) this.rows.shift();
  }

  /** What is on the plot, for the test: times, per-group values and the push windows [[t0, t1]]. */
  summary() {
    const windows = [];
    for (const r of this.rows) {
      if (!r.pushing) continue;
      const last = windows.at(-1);
      if (last && Math.abs(r.t - this.dt - last[1]) < 1e-9) last[1] = r.t;
      else windows.push([r.t, r.t]);
    }
    return { groups: this.groups.map((g) => g.name), shown: this.groups.filter((_, i) => this.shown[i]).map((g) => g.name),
      types: this.types, n: this.rows.length, t0: this.rows[0]?.t ?? null,
      t1: this.rows.at(-1)?.t ?? null, last: this.rows.at(-1)?.vals ?? null, push_windows: windows };
  }

  draw() {
    const c = this.canvas, w = c.clientWidth, h = c.clientHeight;
    if (!w || !h || !this.shown) return;
    const dpr = Math.min(globalThis.devicePixelRatio || 1, 2);
    if (c.width !== Math.round(w * dpr)) [c.width, c.height] = [Math.round(w * dpr), Math.round(h * dpr)];
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const L = 34, R = 6, T = 6, B = 18, pw = w - L - R, ph = h - T - B;
    const t1 = Math.max(this.rows.at(-1)?.t ?? 0, PLOT_SECONDS), t0 = t1 - PLOT_SECONDS;
    const X = (t) => L + ((t - t0) / PLOT_SECONDS) * pw, Y = (v) => T + (1 - (v - this.lo) / (this.hi - this.lo)) * ph;
    g.font = "10px system-ui, sans-serif";
    g.fillStyle = "#5c6b78";
    g.strokeStyle = "#e3e8ed";
    g.lineWidth = 1;
    const step = (this.hi - this.lo) / 4;
    for (let v = this.lo; v <= this.hi + 1e-9; v += step) {
      g.beginPath();
      g.moveTo(L, Y(v));
      g.lineTo(L + pw, Y(v));
      g.stroke();
      g.fillText(String(Math.round(v)), 4, Y(v) + 3);
    }
    for (let t = Math.ceil(t0); t <= t1; t++) g.fillText(`${t} s`, X(t) - 8, h - 4);
    g.fillStyle = "rgba(230,119,0,0.35)";
    for (const r of this.rows) if (r.pushing) g.fillRect(X(r.t - this.dt), T, Math.max(1, X(r.t) - X(r.t - this.dt)), ph);
    g.strokeStyle = "#c92a2a";
    g.beginPath();
    g.moveTo(L, Y(this.lo));
    g.lineTo(L + pw, Y(this.lo));
    g.stroke();
    this.groups.forEach((grp, i) => {
      if (!this.shown[i]) return;
      g.strokeStyle = grp.color;
      g.setLineDash(this.type ? [] : grp.dash);
      g.lineWidth = 1.6;
      g.beginPath();
      let pen = false;
      for (const r of this.rows) {
        if (!r.vals) { pen = false; continue; }
        const x = X(r.t), y = Y(Math.min(this.hi, Math.max(this.lo, r.vals[i])));
        if (pen) g.lineTo(x, y); else g.moveTo(x, y);
        pen = true;
      }
      g.stroke();
      g.setLineDash([]);
    });
  }
}
