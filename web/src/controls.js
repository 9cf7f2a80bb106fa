// The page's inputs: keys that act on the robot wherever the focus is (but a text field), the touch pad,
// the command sliders, and the push form, whose values are checked before a push (a refused push says
// which field and why, next to the form).

const $ = (id) => document.getElementById(id);

/** Fields that take typed text: keys there are typing, not commands (number fields included). */
export function isTextField(el) {
  if (!el) return false;
  if (el instanceof HTMLTextAreaElement || el.isContentEditable) return true;
  return el instanceof HTMLInputElement && !["range", "checkbox", "radio", "button", "submit", "reset", "color", "file"].includes(el.type);
}

const BUMP = { w: [0, 0.1], arrowup: [0, 0.1], s: [0, -0.1], arrowdown: [0, -0.1], q: [1, 0.1], e: [1, -0.1],
  a: [2, 0.1], arrowleft: [2, 0.1], d: [2, -0.1], arrowright: [2, -0.1] };

/**
 * Keyboard: `act` {bump(i, delta), push(), reset(), pause(), stop(), camera()}. Listens in the capture phase
 * and cancels the default, so a focused select, slider or button does not also take the key (a mode picked
 * with the mouse keeps the focus: ↑/↓ would switch the policy, Space would press the button again).
 */
export function bindKeys(act) {
  window.addEventListener("keydown", (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (isTextField(e.target)) {
      if (e.key === "Escape") e.target.blur();  // leave the field; keys drive the robot again
      return;
    }
    const k = e.key.toLowerCase(), bump = BUMP[k];
    if (bump) act.bump(...bump);
    else if (k === " ") { if (!e.repeat) act.push(); }
    else if (k === "r") act.reset();
    else if (k === "p") act.pause();
    else if (k === "x") act.stop();
    else if (k === "c") act.camera();
    else return;
    e.preventDefault();
    e.stopPropagation();
  }, true);
  // a button activates on Space's keyup: cancel that too, the keydown already pushed
  window.addEventListener("keyup", (e) => {
    if (e.key === " " && !isTextField(e.target)) e.preventDefault();
  }, true);
}

/** The touch pad and strip buttons (also clickable): same actions as the keys. */
export function bindPad(act) {
  const on = (id, fn) => $(id).addEventListener("click", fn);
  on("pad-fwd", () => act.bump(0, 0.1));
  on("pad-back", () => act.bump(0, -0.1));
  on("pad-left", () => act.bump(2, 0.1));
  on("pad-right", () => act.bump(2, -0.1));
  on("stop-cmd", () => act.stop());
  on("push-btn", () => act.push());
  on("push-paper", () => act.pushPaper());
  on("ten-push", () => act.tenPushes());
  on("reset", () => act.reset());
  on("pause", () => act.pause());
  on("cam-reset", () => act.camera());
}

const FIELDS = [
  ["push-force", "force_n", "force [N]", 1, 600],
  ["push-angle", "angle_deg", "direction [°]", -360, 360],
  ["push-duration", "duration_s", "duration [s]", 0.02, 1],
];

/** Put a push {force_n, angle_deg, duration_s} into the form. */
export function setPushForm(p) {
  for (const [id, key] of FIELDS) $(id).value = String(p[key]);
  showPushError(null);
}

function showPushError(msg, id = null) {
  for (const [fid] of FIELDS) $(fid).removeAttribute("aria-invalid");
  if (id) $(id).setAttribute("aria-invalid", "true");
  $("push-error").textContent = msg ?? "";
  $("push-error").hidden = msg === null;
}

/**
 * The form's push, checked: {ok: true, push} or {ok: false, error} (also shown under the form, the field
 * marked). Refused: an empty or non-numeric field, a force outside 1–600 N, a duration outside 0.02–1 s.
 */
export function readPushForm() {
  const push = {};
  for (const [id, key, label, lo, hi] of FIELDS) {
    const raw = $(id).value.trim(), v = Number(raw);
    let why = null;
    if (raw === "" || !Number.isFinite(v)) why = `enter a number`;
    else if (v < lo || v > hi) why = `${raw} is outside ${lo} to ${hi}`;
    if (why) {
      const error = `Push refused: ${label}: ${why}.`;
      showPushError(error, id);
      return { ok: false, error };
    }
    push[key] = v;
  }
  showPushError(null);
  return { ok: true, push };
}

/** Clear a field's error as soon as it is edited. */
export function bindPushForm() {
  for (const [id] of FIELDS) $(id).addEventListener("input", () => readPushForm());
  $("push-form").addEventListener("submit", (e) => e.preventDefault());
}
