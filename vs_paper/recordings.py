"""Push recordings: replay evaluated MJX push rollouts as one GIF, every mode side by side in sync.

The frames show exactly what the evaluation env simulated (:func:`vs_paper.evaluate.push_rollout`):
each frame copies the recorded ``qpos`` into a ``mujoco.MjData`` and runs forward kinematics, so no
second physics is involved. A red arrow marks the push while its force acts; each panel is labelled
with its mode and outcome. Needs an offscreen GL context (``MUJOCO_GL=egl`` or ``osmesa``); use
:func:`gl_problem` to find out whether one exists before simulating anything.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from vs_paper import go2, stiffness
from vs_paper.policies import split_policy_name

PANEL = (240, 180)  # [px] width, height of one mode's panel
HEADER = 20  # [px] caption strip above the grid
ARROW_LENGTH = 0.45  # [m] drawn length of the push arrow (not scaled with the force)
PUSH_SLOWDOWN = 4  # frames while the push acts stay this many times longer (0.1 s would be 2-3 frames)
_OK, _BAD = (120, 230, 120), (255, 110, 110)


def gl_problem() -> str | None:
    """None when an offscreen GL context can be created here, else a sentence saying why not."""
    try:
        r = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"), 8, 8)
        r.render()
        r.close()
    except Exception as e:  # noqa: BLE001 - any failure means: no offscreen rendering here
        return (f"offscreen rendering is unavailable ({type(e).__name__}: {e}); set MUJOCO_GL=egl "
                "(GPU, or Mesa's EGL on a CPU) or MUJOCO_GL=osmesa (needs libOSMesa)")
    return None


def check_modes(modes: Sequence[str], policy_root: str | Path | None = None) -> tuple[str, ...]:
    """``modes`` as a tuple, or ValueError naming the unknown ones: each a registered mode (``<MODE>_blind``
    is allowed) or, given ``policy_root``, a policy folder under it (a grouping of one's own: its meta.json
    defines the mode, which loading the policy registers)."""
    modes = (modes,) if isinstance(modes, str) else tuple(modes)
    if not modes:
        raise ValueError("no modes given for the push recording")
    bad = [m for m in modes if not isinstance(m, str) or (
        split_policy_name(m)[0] not in stiffness.MODES and not (policy_root is not None and Path(policy_root, m).is_dir()))]
    if bad:
        raise ValueError(f"unknown mode(s) {bad}; valid: {sorted(stiffness.MODES)} (optionally with '_blind')"
                         + (f" or a policy folder under {policy_root}" if policy_root is not None else ""))
    return modes


def _camera(lookat, azimuth: float) -> mujoco.MjvCamera:
    """Looks at ``lookat`` [m] from ``azimuth`` [deg] (MuJoCo's: the viewing direction; 0 looks along +x).

    Fixed for the whole recording (not tracking): the drift a push causes stays visible, and the static floor
    keeps the GIF small (unchanged pixels are not stored again, :func:`save_gif`).
    """
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance, cam.azimuth, cam.elevation = 1.9, float(azimuth), -20.0
    return cam


def recording_lookat(rollouts: dict, steps: Sequence[int]) -> np.ndarray:
    """One camera target [m] for every panel: the mean trunk xy over ``steps`` of all rollouts, z 0.2 m."""
    xy = np.concatenate([np.asarray(r["qpos"])[list(steps), :2] for r in rollouts.values()])
    return np.array([*xy.mean(axis=0), 0.2])


def _add_arrow(scene, tip, direction, rgba=(0.95, 0.1, 0.1, 1.0), width=0.04):
    """Append an arrow geom ending at ``tip`` [m], pointing along the unit xy ``direction``."""
    if scene.ngeom >= scene.maxgeom:
        return
    tail = tip - ARROW_LENGTH * np.asarray(direction, np.float64)
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, width, tail, tip)
    scene.ngeom += 1


def render_panel(qpos, push, frames: Sequence[int], lookat=None, azimuth: float = 0.0,
                 size: tuple[int, int] = PANEL, model=None) -> np.ndarray:
    """RGB frames of one rollout: ``qpos`` ``[T, 19]``, ``push`` ``[T, 2]`` [N] (world xy force per step).

    ``frames`` are the control-step indices to draw, seen by a fixed camera aimed at ``lookat`` [m]
    (default: the trunk's start position) from ``azimuth`` [deg] (0 = from behind). Returns uint8
    ``[len(frames), height, width, 3]``; raises if no offscreen GL context can be created.
    """
    qpos, push = np.asarray(qpos, np.float64), np.asarray(push, np.float64)
    if qpos.ndim != 2 or push.shape != (len(qpos), 2):
        raise ValueError(f"qpos {qpos.shape} and push {push.shape}: want [T, nq] and [T, 2]")
    w, h = size
    if w < 16 or h < 16:
        raise ValueError(f"panel size {size}: want (width, height) of at least 16 px")
    frames = list(frames)
    if frames and not (0 <= min(frames) and max(frames) < len(qpos)):
        raise ValueError(f"frame indices {min(frames)}..{max(frames)} outside the {len(qpos)} recorded steps")
    m = model if model is not None else go2.load_model(contacts="all")
    if qpos.shape[1] != m.nq:
        raise ValueError(f"qpos has {qpos.shape[1]} columns, the model {m.nq}")
    d = mujoco.MjData(m)
    opt = mujoco.MjvOption()
    opt.sitegroup[:] = 0  # hide sites; show visual (1) and collision (3) geoms, as sim2sim's video does
    opt.geomgroup[1] = opt.geomgroup[3] = 1
    cam = _camera(qpos[0, :3] if lookat is None else np.asarray(lookat, np.float64), azimuth)
    out = np.empty((len(frames), h, w, 3), np.uint8)
    renderer = mujoco.Renderer(m, h, w)
    try:
        for i, k in enumerate(frames):
            d.qpos[:] = qpos[k]
            mujoco.mj_kinematics(m, d)  # positions only: nothing is simulated here
            renderer.update_scene(d, camera=cam, scene_option=opt)
            f = np.linalg.norm(push[k])
            if f > 0:
                _add_arrow(renderer.scene, qpos[k, :3] - 0.12 * np.append(push[k] / f, 0.0),
                           np.append(push[k] / f, 0.0))
            out[i] = renderer.render()
    finally:
        renderer.close()
    return out


def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def label_panel(frames: np.ndarray, title: str, outcome: str, fell: bool) -> np.ndarray:
    """``frames`` ``[F, H, W, 3]`` with ``title`` top-left and ``outcome`` (green, or red if ``fell``) below it."""
    from PIL import Image, ImageDraw

    out = np.empty_like(frames)
    for i, fr in enumerate(frames):
        img = Image.fromarray(fr)
        dr = ImageDraw.Draw(img)
        dr.text((6, 4), title, fill=(255, 255, 255), font=_font(15), stroke_width=2, stroke_fill=(0, 0, 0))
        dr.text((6, 22), outcome, fill=_BAD if fell else _OK, font=_font(12), stroke_width=2, stroke_fill=(0, 0, 0))
        out[i] = np.asarray(img)
    return out


def grid(panels: Sequence[np.ndarray], captions: Sequence[str], cols: int | None = None) -> np.ndarray:
    """Tile equal-shape panels ``[F, H, W, 3]`` row by row under a caption strip (one caption per frame).

    Returns uint8 ``[F, HEADER + rows·H, cols·W, 3]``; empty cells are black.
    """
    from PIL import Image, ImageDraw

    if not panels:
        raise ValueError("no panels to tile")
    shape = panels[0].shape
    if any(p.shape != shape for p in panels):
        raise ValueError(f"panels differ in shape: {[p.shape for p in panels]}")
    n_f, h, w, _ = shape
    if len(captions) != n_f:
        raise ValueError(f"{len(captions)} captions for {n_f} frames")
    cols = cols or (len(panels) if len(panels) <= 3 else math.ceil(len(panels) / 2))
    rows = math.ceil(len(panels) / cols)
    out = np.zeros((n_f, HEADER + rows * h, cols * w, 3), np.uint8)
    out[:, :HEADER] = 245
    for j, p in enumerate(panels):
        r, c = divmod(j, cols)
        out[:, HEADER + r * h:HEADER + (r + 1) * h, c * w:(c + 1) * w] = p
    for i, cap in enumerate(captions):
        img = Image.fromarray(out[i, :HEADER])
        ImageDraw.Draw(img).text((5, 3), cap, fill=(20, 20, 20), font=_font(12))
        out[i, :HEADER] = np.asarray(img)
    return out


def outcome_text(fell: bool, fall_time: float, push_time: float) -> str:
    """'recovered', 'fell at 3.64 s' or 'fell at 1.20 s, before the push' (times [s])."""
    if not fell:
        return "recovered"
    return f"fell at {fall_time:.2f} s" + (", before the push" if fall_time < push_time else "")


def save_gif(frames: np.ndarray, path, durations_ms: Sequence[int], colors: int = 192) -> Path:
    """Write uint8 ``[F, H, W, 3]`` frames as a looping GIF; ``durations_ms`` per frame.

    One palette of ``colors`` (< 256) for all frames, from 8 of them; in every later frame the
    pixels whose colour index did not change are transparent (drawn over the previous frame), which
    is what keeps a fixed-camera recording small.
    """
    from PIL import Image

    if len(frames) == 0 or len(durations_ms) != len(frames):
        raise ValueError(f"{len(frames)} frames and {len(durations_ms)} durations: want the same, non-zero number")
    if not 2 <= colors <= 255:
        raise ValueError(f"colors={colors}: want 2..255 (one index is kept for transparency)")
    sample = frames[np.linspace(0, len(frames) - 1, min(8, len(frames))).astype(int)]
    ref = Image.fromarray(np.concatenate(list(sample))).quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
    idx = [np.asarray(Image.fromarray(f).quantize(palette=ref, dither=Image.Dither.NONE)) for f in frames]
    clear = 255  # the transparent index, outside the palette's colours
    pal = ref.getpalette()[: 3 * colors] + [0, 0, 0] * (256 - colors)
    imgs = []
    for i, a in enumerate(idx):
        a = a.copy() if i == 0 else np.where(a == idx[i - 1], clear, a).astype(np.uint8)
        im = Image.fromarray(a, "P")
        im.putpalette(pal)
        imgs.append(im)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")  # whole or not at all: a stopped job leaves no half GIF
    # optimize=False: Pillow's palette optimisation would renumber the colours and break the transparent index
    imgs[0].save(part, format="GIF", save_all=True, append_images=imgs[1:], duration=[int(d) for d in durations_ms],
                 loop=0, optimize=False, disposal=1, transparency=clear)
    part.replace(path)
    return path


def push_recording(rollouts: dict, path, push_time: float, caption: str, start_time: float = 0.0, every: int = 2,
              dt: float = go2.CTRL_DT, azimuth: float = 0.0, size: tuple[int, int] = PANEL,
              cols: int | None = None) -> Path:
    """One GIF of several :func:`vs_paper.evaluate.push_rollout` results (``{title: rollout}``), in sync.

    All panels share one fixed camera (:func:`recording_lookat`, ``azimuth`` [deg]; push angle + 90° shows
    the push side-on, pointing to the right of the image).

    Frames every ``every`` control steps (``dt`` [s] each) from ``start_time`` [s] to the end of the
    shortest rollout; frames while a push acts stay :data:`PUSH_SLOWDOWN` times longer. ``caption``
    heads the grid, followed by the time. Returns ``path``.
    """
    if not rollouts:
        raise ValueError("no rollouts to render")
    if not (isinstance(every, int) and every >= 1):
        raise ValueError(f"every={every!r}: want an int >= 1 (control steps per frame)")
    n = min(len(r["qpos"]) for r in rollouts.values())
    first = int(round(start_time / dt))
    if not 0 <= first < n:
        raise ValueError(f"start_time={start_time} s outside the {n * dt:.2f} s rollouts")
    steps = list(range(first, n, every))
    model = go2.load_model(contacts="all")
    lookat = recording_lookat(rollouts, steps)
    panels = []
    for title, r in rollouts.items():
        frames = render_panel(r["qpos"], r["push"], steps, lookat, azimuth, size, model)
        panels.append(label_panel(frames, title, outcome_text(r["fell"], r["fall_time"], push_time), r["fell"]))
    pushing = [any(np.linalg.norm(r["push"][k]) > 0 for r in rollouts.values()) for k in steps]
    caps = [f"{caption}   t = {(k + 1) * dt:.2f} s" + (f"  (push: {PUSH_SLOWDOWN}x slower)" if p else "")
            for k, p in zip(steps, pushing)]
    base = 1000.0 * every * dt
    durations = [round(base * (PUSH_SLOWDOWN if p else 1)) for p in pushing]
    return save_gif(grid(panels, caps, cols), path, durations)
