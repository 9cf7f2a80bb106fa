// The paper's numbers and ours, read from the CSVs that `make paper` writes to figures/tables/ (the build
// copies them next to the page): nothing here is typed in by hand.

import { need } from "./check.js";

/** The columns the page reads from each table (a table without one is reported, naming the column). */
export const COLUMNS = {
  tracking: ["mode", "speed_mps", "paper", "ours_mean", "ours_sd", "n_seeds", "n_runs"],
  push_success: ["mode", "force_bin", "paper", "ours", "n_success", "n_trials"],
  cot: ["mode", "speed_mps", "paper", "ours_mean", "ours_sd", "n_seeds"],
  sim2sim: ["mode", "scenario", "falls", "trials"],
};

/**
 * Parse a plain CSV (no quoted commas, as figures/tables/ writes them) into objects keyed by the header;
 * `where` (the file) and `required` (column names) make a malformed table an ExportError naming both.
 */
export function parseCsv(text, where = "table", required = []) {
  const lines = text.trim().split(/\r?\n/);
  const head = lines[0].split(",");
  for (const c of required) need(head.includes(c), `${where}: column "${c}" is missing (header: ${lines[0].slice(0, 120)})`);
  return lines.slice(1).map((l, i) => {
    const cells = l.split(",");
    need(cells.length === head.length, `${where}: line ${i + 2} has ${cells.length} cells, the header ${head.length}`);
    return Object.fromEntries(head.map((h, k) => [h, cells[k]]));
  });
}

const num = (s) => (s === "" || s === undefined ? NaN : Number(s));

function fmt(x, digits) {
  return Number.isFinite(x) ? x.toFixed(digits) : "–";
}

/**
 * Rows to show for `mode`: [{section, what, paper, ours}], strings ready for a table. `tables` maps a CSV's
 * name (tracking, push_success, cot, sim2sim) to its parsed rows. A mode the paper did not train gets
 * "not in the paper" for the paper's column.
 */
export function modeRows(tables, mode) {
  const rows = [];
  const pick = (name) => (tables[name] || []).filter((r) => r.mode === mode);
  for (const r of pick("tracking")) {
    rows.push({ section: "tracking error [m/s]", what: `${num(r.speed_mps)} m/s`, paper: fmt(num(r.paper), 3),
      ours: `${fmt(num(r.ours_mean), 3)} ± ${fmt(num(r.ours_sd), 3)}`, note: `${r.n_seeds} seeds, ${r.n_runs} runs` });
  }
  for (const r of pick("push_success")) {
    rows.push({ section: "push success [%]", what: `${r.force_bin} N`, paper: fmt(num(r.paper), 1),
      ours: fmt(num(r.ours), 1), note: `${r.n_success}/${r.n_trials} trials` });
  }
  for (const r of pick("cot")) {
    rows.push({ section: "cost of transport", what: `${num(r.speed_mps)} m/s`, paper: fmt(num(r.paper), 3),
      ours: `${fmt(num(r.ours_mean), 3)} ± ${fmt(num(r.ours_sd), 3)}`, note: `${r.n_seeds} seeds` });
  }
  const inPaper = rows.length > 0;
  const byScenario = {};
  for (const r of pick("sim2sim")) {
    const s = (byScenario[r.scenario] ??= { falls: 0, trials: 0 });
    s.falls += num(r.falls);
    s.trials += num(r.trials);
  }
  for (const [scenario, s] of Object.entries(byScenario)) {
    rows.push({ section: "plain MuJoCo (sim2sim), falls", what: scenario, paper: "–",
      ours: `${s.falls} / ${s.trials}`, note: "seeds × trials" });
  }
  return { rows, inPaper };
}
