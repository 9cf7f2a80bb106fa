// Checking the files the page reads (an export's deploy.json, the build's manifest.json) field by field
// before anything uses them: a malformed file stops with one message naming the file and the field
// ("export/PLS/deploy.json: action.stiffness.kp_range is missing"), never a TypeError from deep inside.

/** A file the page cannot use: `message` names the file and the field. */
export class ExportError extends Error {
  constructor(message) {
    super(message);
    this.name = "ExportError";
  }
}

export function need(cond, message) {
  if (!cond) throw new ExportError(message);
}

/** Field `path` ("a.b.c") of `obj`, or throw "where: a.b.c is missing". */
export function field(obj, path, where) {
  let v = obj;
  for (const k of path.split(".")) {
    need(v !== null && typeof v === "object" && k in v, `${where}: ${path} is missing`);
    v = v[k];
  }
  return v;
}

const isNum = (v) => typeof v === "number" && Number.isFinite(v);
const isInt = (v) => Number.isInteger(v);

/** Typed getters: each returns the value or throws naming the file, the field and what was wanted. */
export function reader(obj, where) {
  const got = (v) => (v === undefined ? "nothing" : JSON.stringify(v)?.slice(0, 60));
  const r = {
    any: (p) => field(obj, p, where),
    num(p, { min = -Infinity, gt = -Infinity } = {}) {
      const v = field(obj, p, where);
      need(isNum(v) && v >= min && v > gt, `${where}: ${p} is ${got(v)}; want a number${gt > -Infinity ? ` > ${gt}` : ""}` +
        `${min > -Infinity ? ` >= ${min}` : ""}`);
      return v;
    },
    int(p, min = 0) {
      const v = field(obj, p, where);
      need(isInt(v) && v >= min, `${where}: ${p} is ${got(v)}; want an integer >= ${min}`);
      return v;
    },
    str(p) {
      const v = field(obj, p, where);
      need(typeof v === "string" && v.length > 0, `${where}: ${p} is ${got(v)}; want a non-empty string`);
      return v;
    },
    /** An array of `n` numbers (n null: any length >= 1). */
    nums(p, n = null) {
      const v = field(obj, p, where);
      need(Array.isArray(v) && (n === null ? v.length > 0 : v.length === n) && v.every(isNum),
        `${where}: ${p} must be ${n ?? "a list of"} numbers (got ${Array.isArray(v) ? `${v.length} entries` : got(v)})`);
      return v;
    },
    /** [lo, hi] numbers with lo <= hi (`strict`: lo < hi). */
    range(p, strict = false) {
      const v = r.nums(p, 2);
      need(strict ? v[0] < v[1] : v[0] <= v[1], `${where}: ${p} is [${v}]; want [low, high] with low ${strict ? "<" : "<="} high`);
      return v;
    },
    list(p, n = null) {
      const v = field(obj, p, where);
      need(Array.isArray(v) && (n === null || v.length === n), `${where}: ${p} must be a list${n === null ? "" : ` of ${n}`} (got ${got(v)})`);
      return v;
    },
  };
  return r;
}

/** The build's manifest.json: the modes, the default, the Kp axis and the tables (see web/build.mjs). */
export function checkManifest(man, where = "manifest.json") {
  need(man && typeof man === "object", `${where}: not a JSON object`);
  const r = reader(man, where);
  const modes = r.list("modes");
  need(modes.length > 0 && modes.every((m) => typeof m === "string"), `${where}: modes must list at least one export name`);
  need(modes.includes(r.str("default_mode")), `${where}: default_mode "${man.default_mode}" is not one of modes`);
  const lo = r.num("kp_axis_min", { min: 0 }), hi = r.num("kp_axis_max");
  need(hi > lo, `${where}: kp_axis_max ${hi} must exceed kp_axis_min ${lo}`);
  r.list("tables");
  r.any("versions");
  r.any("tables_provenance");
  for (const k of ["default", "paper"]) {
    const p = `pushes.${k}`;
    r.num(`${p}.force_n`, { gt: 0 });
    r.num(`${p}.angle_deg`);
    r.num(`${p}.duration_s`, { gt: 0 });
    r.list(`${p}.measured`);
  }
  return man;
}
