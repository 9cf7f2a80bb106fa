// window.vsDemo: the page's own loop, driven by a test faster than real time and deterministically
// (README, "In the browser"). `h` hands over the page's state and functions (main.js).

export function makeHook(h) {
  const { app } = h;
  /** Run `fn` with the real-time loop stopped, then let it go on as it was. */
  const exclusive = async (fn) => {
    const wasRunning = app.running;
    await h.stopLoop();
    app.busy = true;
    try {
      return await fn();
    } finally {
      app.busy = false;
      if (wasRunning && !app.paused) h.start();
    }
  };
  const needSim = () => { if (!app.sim) throw new Error(app.error ?? "no export loaded"); };
  return {
    /** Versions and the build's manifest. */
    info: () => ({ manifest: app.manifest, mujoco: app.mujoco?.mj_versionString(), ort: h.ort.env.versions?.web }),
    load: (mode) => h.loadMode(mode),
    scenario: (name) => h.setScenario(name),
    quality: (name) => { h.setQuality(name); return h.getState().view; },
    look: (name) => { h.setLook(name); return h.getState().view; },
    getState: h.getState,
    pause: () => { app.paused = true; h.pause(); },
    resume: () => { app.paused = false; h.start(); },
    /** A whole episode from the start state (see scenario.runScenario); the page then shows its last state. */
    run: (opts) => exclusive(async () => {
      needSim();
      const r = await h.runScenario(app.sim, app.policy, { ...opts, log: true });
      if (opts?.command) h.setCommand(opts.command);
      Object.assign(app, { k: r.ticks, fell: r.fell, fallTime: r.fall_time, push: null, lastPushInfo: null,
        last: { kp: r.kp.at(-1), force: null }, vxHistory: r.vx.slice(-Math.round(1 / app.cfg.control_dt)) });
      const [p0, p1] = r.push_window ?? [-1, -1];
      app.plot?.clear();
      r.kp.forEach((kp, k) => app.plot?.push((k + 1) * app.cfg.control_dt, kp, k >= p0 && k < p1));
      h.updateStatus();
      h.draw();
      return r;
    }),
    /** One push at several times (see scenario.pushTrials); the page then shows the start state. */
    pushTrials: (opts) => exclusive(async () => {
      needSim();
      const r = await h.pushTrials(app.sim, app.policy, opts);
      h.resetEpisode();
      return r;
    }),
    /** `n` ticks of the interactive robot now (current command and push), faster than real time. */
    step: (n = 1) => exclusive(async () => {
      needSim();
      for (let i = 0; i < n; i++) await h.advance();
      h.updateStatus();
      h.draw();
      return h.getState();
    }),
    reset: () => exclusive(async () => { if (app.sim) h.resetEpisode(); return h.getState(); }),
    setCommand: (c) => { h.setCommand(c); return [...app.command]; },
    /** Push with the form's values overridden by `opts` (none: the form as it is, checked as the button does). */
    push: (opts) => (opts ? { ok: h.startPush(opts), error: null } : h.pushFromForm()),
  };
}
