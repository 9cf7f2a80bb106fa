// Holding real time: the page measures its own rate (simulated seconds per wall second, frames per
// second) about once a second. At "auto" quality a slow rate steps the drawing down a level (high ->
// medium -> low); where even low is too slow, or the visitor chose a level by hand, the clock says so.

export const LEVELS = ["low", "medium", "high"];
export const ADAPT = { minFactor: 0.95, minFps: 12, patience: 2 };  // samples (≈ 1 s each) before acting

/** Decides from each rate sample; `sample(level, auto, {factor, fps})` -> {level, warning (text or null)}. */
export class Adapt {
  constructor() {
    this.slow = 0;
  }

  reset() {
    this.slow = 0;
  }

  /** A slow sample is said at once where nothing lower can be tried; auto steps down after `patience` of them. */
  sample(level, auto, { factor, fps }) {
    const slow = factor < ADAPT.minFactor || fps < ADAPT.minFps;
    this.slow = slow ? this.slow + 1 : 0;
    if (!slow) return { level, warning: null };
    const lower = LEVELS[LEVELS.indexOf(level) - 1];
    if (auto && lower) {
      if (this.slow < ADAPT.patience) return { level, warning: null };
      this.slow = 0;
      return { level: lower, warning: null };
    }
    const behind = factor < ADAPT.minFactor;
    const what = behind ? `${factor.toFixed(2)}× real time: the robot moves slower than real time` : `${fps.toFixed(0)} fps: the picture is choppy`;
    return { level, warning: auto ? `Too slow here even at low quality (${what}).` : `${level} quality is too slow here (${what}); choose auto.` };
  }
}
