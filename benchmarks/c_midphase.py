"""MuJoCo C's collision midphase on and off, for the model the C evaluation engine steps (one process, the
two alternating, the same inputs): CPU seconds per 1000 physics steps of one env and whether the states
stay bitwise the same.

    python benchmarks/c_midphase.py --steps 3000 --reps 6

One Go2 from its keyframe under a PD law tracking a slow joint sine (feet on the floor, 4 contacts), for
both the engine's model (``cphysics.idle_geoms_removed``: 5 geoms) and the full one (37). Prints a
markdown table; ``off / on`` below 1 means switching the midphase off is faster.
"""
from __future__ import annotations

import argparse
import copy
import time

import mujoco
import numpy as np

from vs_paper import cphysics, go2

KP, KD = 40.0, 1.0  # [N·m/rad], [N·m·s/rad]: a PD law that keeps the feet loaded


def _run(m, steps: int) -> tuple[float, np.ndarray]:
    """``(CPU seconds, final qpos)`` of ``steps`` physics steps from the keyframe."""
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    q0, lim = d.qpos[7:].copy(), np.asarray(go2.TORQUE_LIMITS)
    t = time.process_time()
    for i in range(steps):
        target = q0 + 0.3 * np.sin(0.01 * i + np.arange(12))
        d.ctrl[:12] = np.clip(KP * (target - d.qpos[7:]) - KD * d.qvel[6:], -lim, lim)
        mujoco.mj_step(m, d)
    return time.process_time() - t, d.qpos.copy()


def measure(steps: int, reps: int) -> list[dict]:
    """One row per model: median CPU seconds per 1000 steps with the midphase on and off, their ratio and
    whether every rep's final state is bitwise the same."""
    full = cphysics.c_model(go2.load_model())
    rows = []
    for name, m_on in (("engine's (idle geoms removed)", cphysics.idle_geoms_removed(full)[0]), ("full", full)):
        m_off = copy.copy(m_on)
        m_off.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_MIDPHASE
        out = {"on": [], "off": []}
        for rep in range(reps):  # alternate which goes first: drift on a shared CPU hits both
            for k in (("on", "off") if rep % 2 == 0 else ("off", "on")):
                out[k].append(_run(m_on if k == "on" else m_off, steps))
        on, off = (1000 * float(np.median([t for t, _ in out[k]])) / steps for k in ("on", "off"))
        same = all(np.array_equal(a, b) for (_, a), (_, b) in zip(out["on"], out["off"]))
        rows.append({"model": name, "ngeom": m_on.ngeom, "on": on, "off": off, "same": same})
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=3000, help="physics steps a rep (default 3000)")
    p.add_argument("--reps", type=int, default=6, help="reps of each setting, alternating (default 6)")
    a = p.parse_args(argv)
    if a.steps < 1 or a.reps < 1:
        p.error("--steps and --reps must be >= 1")
    print("| model | geoms | midphase on [CPU-s / 1000 steps] | off | off / on | bitwise same |\n|---|---|---|---|---|---|")
    for r in measure(a.steps, a.reps):
        print(f"| {r['model']} | {r['ngeom']} | {r['on']:.4f} | {r['off']:.4f} | {r['off'] / r['on']:.3f} | "
              f"{'yes' if r['same'] else 'NO'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
