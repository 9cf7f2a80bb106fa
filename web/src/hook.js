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
    ...probes(app),
    /** Versions and the build's manifest. */
    info: () => ({ manifest: app.manifest, mujoco: app.mujoco?.mj_versionString(), ort: h.ort.env.versions?.web, protocol: h.PROTOCOL,
      drag: h.DRAG }),
    load: (mode) => h.loadMode(mode),
    scenario: (name) => h.setScenario(name),
    /** `name` a level or "auto"; "auto" starts at `start` (a level) if given, and adapts from there. */
    quality: (name, start = null) => { h.setQuality(name, start); return h.getState().view; },
    /** The second robot, side by side (`mode` an export, or "none"). */
    twin: (mode) => h.setTwin(mode),
    /** Start "10 pushes" with `seed` (its pushes are drawn from it); step() then runs it. */
    tenPushes: (seed) => h.startProtocol(seed),
    stopTenPushes: () => { h.stopProtocol("stopped by the test"); return h.getState().protocol; },
    look: (name) => { h.setLook(name); return h.getState().view; },
    getState: h.getState,
    pause: () => { app.paused = true; h.pause(); },
    resume: () => { app.paused = false; h.start(); },
    /** A whole episode from the start state (see scenario.runScenario); the page then shows its last state. */
    run: (opts) => exclusive(async () => {
      needSim();
      const r = await h.runScenario(app.sim, app.policy, { ...opts, log: true });
      if (opts?.command) h.setCommand(opts.command);
      app.k = r.ticks;
      Object.assign(app.robot, { fell: r.fell, fallTime: r.fall_time, push: null, lastPush: null,
        last: { kp: r.kp.at(-1), force: null, action: r.action.at(-1) }, vxHistory: r.vx.slice(-Math.round(1 / app.cfg.control_dt)) });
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

/** What the test reads off the page beyond getState(): the terrain around the robot, where a trunk is drawn. */
function probes(app) {
  return {
    /**
     * The rough terrain around the robot: steps moved so far, steps within 1.5 m of the trunk, steps 1–4 m
     * ahead (in x, within 1.5 m sideways), contacts with steps now.
     */
    terrain: () => {
      const sim = app.sim, t = sim?.terrain;
      if (!t) return null;
      const d = sim.d, x = d.qpos[0], y = d.qpos[1], steps = new Set(t.geoms);
      const at = (g) => [d.geom_xpos[3 * g] - x, d.geom_xpos[3 * g + 1] - y];
      const near = t.geoms.filter((g) => Math.hypot(...at(g)) < 1.5).length;
      const ahead = t.geoms.filter((g) => { const [dx, dy] = at(g); return dx >= 1 && dx <= 4 && Math.abs(dy) <= 1.5; }).length;
      let contacts = 0;
      for (let i = 0; i < d.ncon; i++) {
        const c = d.contact.get ? d.contact.get(i) : d.contact[i];
        if (steps.has(c.geom1) || steps.has(c.geom2)) contacts++;
      }
      return { moved: t.moved, near, ahead, contacts, x, y };
    },
    /** Client coordinates [x, y] of robot `i`'s trunk as drawn (where a drag grabs it). */
    trunkOnScreen: (i = 0) => {
      const r = i ? app.twin : app.robot;
      return app.view.toScreen(app.view.trunkOf(i, r.sim.d.qpos).toArray());
    },
  };
}
