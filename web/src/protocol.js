// "10 pushes": the paper's push test (vs_paper.evaluate.push_trials, docs/model.md §10.2), live: each
// trial starts from deploy.json's start state walking at 0.3 m/s, takes one 0.1 s push of U(50, 300) N
// toward a direction U(0°, 360°) in the world frame at control step U{125..175} (t = 2.5–3.5 s), and
// counts as recovered when it has not fallen by the end of its 5 s (vs_paper.randomization.PUSH_TEST).
// The page has no domain randomization, so this is the paper's "without DR" test, ten trials of it.

export const PROTOCOL = { speed_mps: 0.3, force_n: [50, 300], angle_deg: [0, 360], duration_s: 0.1,
  push_step: [125, 175], episode_s: 5, trials: 10 };
const FALL_SHOWN_S = 1.0;  // [s] a trial where every robot fell ends this long after the last fall

/** A small seeded generator (mulberry32): the same seed draws the same ten pushes. */
export function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

/** The ten pushes for `seed`: [{force_n, angle_deg, duration_s, frame: "world", step}]. */
export function drawPushes(seed, p = PROTOCOL) {
  const u = rng(seed), out = [];
  for (let i = 0; i < p.trials; i++) {
    const force_n = Math.round(p.force_n[0] + (p.force_n[1] - p.force_n[0]) * u());
    const angle_deg = Math.round(p.angle_deg[0] + (p.angle_deg[1] - p.angle_deg[0]) * u()) % 360;
    const step = p.push_step[0] + Math.floor((p.push_step[1] - p.push_step[0] + 1) * u());
    out.push({ force_n, angle_deg, duration_s: p.duration_s, frame: "world", step });
  }
  return out;
}

/**
 * The run: `robots` the names of the robots taking part; after each tick call tick(k, fell [bool per robot])
 * -> what the page must do: {push} at the push step, {next} to reset for the next trial, {done} at the end.
 */
export class TenPushes {
  constructor(seed, robots) {
    Object.assign(this, { seed, robots, pushes: drawPushes(seed), trial: 0, results: [], fellAt: null, done: false });
  }

  current() {
    return this.pushes[this.trial];
  }

  tick(k, fell, dt) {
    if (this.done) return {};
    const p = this.current(), end = Math.round(PROTOCOL.episode_s / dt);
    if (k === p.step) return { push: p };
    if (fell.every(Boolean) && this.fellAt === null) this.fellAt = k;
    const allFellLongAgo = this.fellAt !== null && k - this.fellAt >= Math.round(FALL_SHOWN_S / dt);
    if (k < end && !allFellLongAgo) return {};
    this.results.push({ ...p, recovered: fell.map((f) => !f) });
    this.fellAt = null;
    this.trial++;
    if (this.trial === this.pushes.length) this.done = true;
    return this.done ? { done: true } : { next: true };
  }

  /** Recovered so far, per robot. */
  score() {
    return this.robots.map((_, i) => this.results.filter((r) => r.recovered[i]).length);
  }

  /** One line for the page: where the run is and what each robot got. */
  text(k, dt) {
    const n = this.results.length, score = this.score();
    const got = this.robots.map((m, i) => `${m} ${score[i]}/${n}`).join(", ");
    if (this.done) return `10 pushes done: recovered ${got}.`;
    const p = this.current(), t = p.step * dt;
    const when = k < p.step ? `at t = ${t.toFixed(2)} s` : `at t = ${t.toFixed(2)} s, judged at ${PROTOCOL.episode_s} s`;
    return `10 pushes: push ${this.trial + 1}/10, ${p.force_n} N toward ${p.angle_deg}° ${when} · recovered so far: ${got}.`;
  }

  summary() {
    return { seed: this.seed, trial: this.trial, done: this.done, results: this.results, score: this.score(), pushes: this.pushes };
  }
}
