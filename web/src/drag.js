// Drag to push: press on the robot with the mouse or a finger and pull. The force on the trunk is
// proportional to how far the pointer is from the point grabbed (which moves with the trunk), in the
// horizontal plane through that point, like a spring: MuJoCo's own viewer perturbs bodies the same way.
// Pressing anywhere else orbits the camera as before.

export const DRAG = { newtonPerMetre: 400, maxN: 600 };  // 0.3 m of drag = 120 N, the default push
const START_PX = 4;  // a press on the robot becomes a push once the pointer has moved this far (a click is not one)

/**
 * Listen on `box` (the view's container, capture phase: ahead of the camera's own handlers) for drags that
 * start on a robot of `view`. `hooks`: grab(rig) -> bool (false: not now, e.g. fallen; asked once the pointer
 * has moved), trunk(rig) -> [x, y, z] where rig's trunk is drawn, release(peakN). Returns {force() -> [fx, fy, 0] N or null, state()}.
 */
export function bindDrag(box, view, hooks) {
  let drag = null;  // {rig, id, offset [dx, dy] from the trunk, z, pointer [x, y], peak, at [x, y] px, pushing}
  const force = () => {
    if (!drag?.pushing) return null;
    const t = hooks.trunk(drag.rig);
    const dx = drag.pointer[0] - (t[0] + drag.offset[0]), dy = drag.pointer[1] - (t[1] + drag.offset[1]);
    let fx = DRAG.newtonPerMetre * dx, fy = DRAG.newtonPerMetre * dy;
    const n = Math.hypot(fx, fy);
    if (n > DRAG.maxN) [fx, fy] = [(fx * DRAG.maxN) / n, (fy * DRAG.maxN) / n];
    drag.peak = Math.max(drag.peak, Math.min(n, DRAG.maxN));
    return [fx, fy, 0];
  };
  const end = () => {
    const was = drag;
    drag = null;
    removeEventListener("pointermove", move, true);
    removeEventListener("pointerup", up, true);
    removeEventListener("pointercancel", up, true);
    if (was?.pushing) hooks.release(was.peak);
  };
  function move(e) {
    if (!drag || e.pointerId !== drag.id) return;
    e.preventDefault();
    if (!drag.pushing) {
      if (Math.hypot(e.clientX - drag.at[0], e.clientY - drag.at[1]) < START_PX) return;
      if (!hooks.grab(drag.rig)) {
        end();
        return;
      }
      drag.pushing = true;
    }
    drag.pointer = view.onPlane(e.clientX, e.clientY, drag.z) ?? drag.pointer;
  }
  function up(e) {
    if (drag && e.pointerId === drag.id) end();
  }
  box.addEventListener("pointerdown", (e) => {
    if (drag || (e.pointerType === "mouse" && e.button !== 0)) return;
    const hit = view.pick(e.clientX, e.clientY);
    if (!hit) return;
    const t = hooks.trunk(hit.rig);
    drag = { rig: hit.rig, id: e.pointerId, offset: [hit.point[0] - t[0], hit.point[1] - t[1]], z: hit.point[2],
      pointer: [hit.point[0], hit.point[1]], peak: 0, at: [e.clientX, e.clientY], pushing: false };
    e.stopPropagation();  // not an orbit (the default stays: a click still moves the focus)
    addEventListener("pointermove", move, true);
    addEventListener("pointerup", up, true);
    addEventListener("pointercancel", up, true);
  }, true);
  return { force, state: () => (drag?.pushing ? { rig: drag.rig, pointer: drag.pointer, offset: drag.offset } : null) };
}
