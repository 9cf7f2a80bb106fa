// three.js view of one MuJoCo model, or two side by side: one mesh per geom of the visual (1) and collision
// (3) groups and the terrain (or the Go2's meshes on the bodies), posed from MjData every frame; MuJoCo's
// z-up world is kept as it is. The floor is one checkered plane kept under the camera, so it never ends.
// The camera follows the robot, stays above the floor and has a home; the quality level trades shadows and
// resolution for frame rate (software WebGL draws the shadow pass and every pixel on the CPU).

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const GEOM = { PLANE: 0, SPHERE: 2, CAPSULE: 3, ELLIPSOID: 4, CYLINDER: 5, BOX: 6 };
const GEOM_OBJ = 5;  // mjOBJ_GEOM
const BODY_OBJ = 1;  // mjOBJ_BODY
const SHOWN_GROUPS = new Set([0, 1, 3]);  // as vs_paper.sim2sim's clips: floor, visual and collision geoms
/**
 * Quality levels: drawn pixels per CSS pixel (null: the screen's own ratio, 1.5 to 2: supersampled, as there
 * is no MSAA) and shadows. Measured in headless Chromium's software WebGL on the 2-core VM at 1400 × 980
 * (web/test/rate.mjs, README): low ≈ 20 fps, medium ≈ 6–8 fps, high slower; all near 1× real time,
 * since the physics catches up between frames. "auto" takes low on a software renderer, high on a GPU.
 */
export const QUALITY = {
  low: { scale: 0.5, shadows: false },
  medium: { scale: 1, shadows: false },
  high: { scale: null, shadows: true },
};
const SOFTWARE = /swiftshader|llvmpipe|softpipe|software|microsoft basic render/i;
const BODY_NAMES = { base: "trunk" };  // menagerie's body names -> assets/go2.xml's (the same frames)
const HOME = { back: 1.1, side: -1.4, height: 0.7, targetZ: 0.28 };  // camera behind-right of the start

function checkerTexture() {
  const c = document.createElement("canvas");
  c.width = c.height = 128;
  const g = c.getContext("2d");
  for (let i = 0; i < 2; i++) {
    for (let j = 0; j < 2; j++) {
      g.fillStyle = (i + j) % 2 ? "#59666f" : "#404b55";
      g.fillRect(i * 64, j * 64, 64, 64);
    }
  }
  const t = new THREE.CanvasTexture(c);
  t.wrapS = t.wrapT = THREE.RepeatWrapping;
  t.colorSpace = THREE.SRGBColorSpace;
  return t;
}

function geometryFor(type, size) {
  switch (type) {
    case GEOM.SPHERE: return new THREE.SphereGeometry(size[0], 20, 14);
    case GEOM.ELLIPSOID: return new THREE.SphereGeometry(1, 20, 14).scale(size[0], size[1], size[2]);
    case GEOM.CAPSULE: return new THREE.CapsuleGeometry(size[0], 2 * size[1], 6, 16).rotateX(Math.PI / 2);
    case GEOM.CYLINDER: return new THREE.CylinderGeometry(size[0], size[0], 2 * size[1], 24).rotateX(Math.PI / 2);
    case GEOM.BOX: return new THREE.BoxGeometry(2 * size[0], 2 * size[1], 2 * size[2]);
    default: return null;
  }
}

/** A row-major 3×3 rotation `m` [9] at `r` and position `p` [3] at `q`, into a three.js Matrix4. */
function setPose(matrix, m, r, p, q) {
  matrix.set(m[r], m[r + 1], m[r + 2], p[q], m[r + 3], m[r + 4], m[r + 5], p[q + 1], m[r + 6], m[r + 7], m[r + 8], p[q + 2], 0, 0, 0, 1);
}

const FLOOR = { size: 60, tile: 1 };  // [m] the drawn floor, re-centred under the camera on whole tiles: endless
const ARROW = { metresPerNewton: 1 / 250, shaft: 0.022, headLength: 0.16, headRadius: 0.07, gap: 0.17 };

/** A red arrow (shaft and head, unlit so that it reads at every quality): scaled to the force by draw(). */
function makeArrow() {
  const mat = new THREE.MeshBasicMaterial({ color: 0xd62828 });
  const shaft = new THREE.Mesh(new THREE.CylinderGeometry(ARROW.shaft, ARROW.shaft, 1, 12).translate(0, 0.5, 0), mat);
  const head = new THREE.Mesh(new THREE.ConeGeometry(ARROW.headRadius, ARROW.headLength, 16).translate(0, ARROW.headLength / 2, 0), mat);
  const arrow = new THREE.Group();
  arrow.add(shaft, head);
  arrow.visible = false;
  arrow.userData = { shaft, head, length: 0, force_n: 0 };
  return arrow;
}

/** Point `arrow` at `target` (a Vector3) with the force `f` [fx, fy, fz] N: its length grows with |f|. */
function aimArrow(arrow, target, f) {
  const n = Math.hypot(f[0], f[1], f[2]);
  if (!(n > 0)) {
    arrow.visible = false;
    return;
  }
  const dir = new THREE.Vector3(f[0] / n, f[1] / n, f[2] / n), shaftLen = Math.max(0.04, n * ARROW.metresPerNewton);
  const tip = target.clone().sub(dir.clone().multiplyScalar(ARROW.gap));
  const { shaft, head } = arrow.userData;
  shaft.scale.set(1, shaftLen, 1);
  head.position.set(0, shaftLen, 0);
  arrow.position.copy(tip.sub(dir.clone().multiplyScalar(shaftLen + ARROW.headLength)));
  arrow.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), dir);
  Object.assign(arrow.userData, { length: shaftLen + ARROW.headLength, force_n: n });
  arrow.visible = true;
}

/**
 * The model's own geoms as meshes: not the floor plane (the view draws one that follows the camera), not the
 * robot's where `drawMeshes` (the Go2's meshes stand for them), not the terrain (group 0) unless `terrain`.
 */
function geomMeshes(mujoco, model, solid, drawMeshes, terrain) {
  const out = [];
  const size = model.geom_size, rgba = model.geom_rgba, types = model.geom_type, groups = model.geom_group;
  for (let g = 0; g < model.ngeom; g++) {
    if (!SHOWN_GROUPS.has(groups[g]) || types[g] === GEOM.PLANE) continue;
    if (groups[g] === 0 ? !terrain : drawMeshes) continue;
    const geo = geometryFor(types[g], [size[3 * g], size[3 * g + 1], size[3 * g + 2]]);
    if (!geo) continue;
    const color = new THREE.Color(rgba[4 * g], rgba[4 * g + 1], rgba[4 * g + 2]);
    const ghost = groups[g] === 3 && !solid.includes(mujoco.mj_id2name(model, GEOM_OBJ, g));
    const mesh = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color, roughness: 0.55, metalness: 0.1,
      transparent: ghost, opacity: ghost ? 0.25 : 1, depthWrite: !ghost }));
    mesh.castShadow = !ghost;
    mesh.receiveShadow = groups[g] === 0;  // terrain steps
    mesh.matrixAutoUpdate = false;
    mesh.userData.robot = groups[g] !== 0;  // what a drag can grab
    out.push([g, mesh]);
  }
  return out;
}

/** The Go2's meshes (see parseMeshes) on the model's bodies: [{mesh, body, local}]. */
function bodyMeshes(mujoco, model, meshes) {
  return meshes.geoms.map((g) => {
    const body = mujoco.mj_name2id(model, BODY_OBJ, BODY_NAMES[g.body] ?? g.body);
    if (body < 0) throw new Error(`assets/go2_meshes.bin: the model has no body "${g.body}" to draw mesh ${g.mesh} on`);
    const mesh = new THREE.Mesh(meshes.geometry[g.mesh], new THREE.MeshStandardMaterial({
      color: new THREE.Color(g.rgba[0], g.rgba[1], g.rgba[2]), roughness: 0.6, metalness: 0.15 }));
    const [w, x, y, z] = g.quat;
    const local = new THREE.Matrix4().compose(new THREE.Vector3(...g.pos), new THREE.Quaternion(x, y, z, w), new THREE.Vector3(1, 1, 1));
    mesh.castShadow = true;
    mesh.matrixAutoUpdate = false;
    Object.assign(mesh.userData, { shared: true, robot: true });
    return { mesh, body, local };
  });
}

/**
 * One robot's drawing ("rig"): `spec` {model, solid (geom names drawn solid: the feet), payload {body, size}
 * or null, meshes (parseMeshes) or null, look "meshes" | "spheres", offset [dx, dy] m where it is drawn,
 * terrain: draw its world's terrain too (the second of two robots side by side does not: its steps would
 * lie over the first one's)}.
 */
function buildRig(mujoco, spec) {
  const { model, solid = [], payload = null, meshes = null, look = "meshes", offset = [0, 0], terrain = true } = spec;
  const drawMeshes = !!meshes && look === "meshes";
  const group = new THREE.Group();
  group.position.set(offset[0], offset[1], 0);
  const rig = { group, offset, look: drawMeshes ? "meshes" : "spheres", meshes: geomMeshes(mujoco, model, solid, drawMeshes, terrain),
    bodyMeshes: drawMeshes ? bodyMeshes(mujoco, model, meshes) : [], payload: null, arrow: makeArrow() };
  for (const [, mesh] of rig.meshes) group.add(mesh);
  for (const { mesh } of rig.bodyMeshes) group.add(mesh);
  if (payload) {  // a visual only: the physics adds the mass to the trunk (vs_paper.sim2sim's payload scenario)
    const [sx, sy, sz] = payload.size;
    const box = new THREE.Mesh(new THREE.BoxGeometry(2 * sx, 2 * sy, 2 * sz).translate(0, 0, 0.057 + sz),
      new THREE.MeshStandardMaterial({ color: "#d9480f", roughness: 0.7 }));
    box.castShadow = true;
    box.matrixAutoUpdate = false;
    box.userData.robot = true;
    group.add(box);
    rig.payload = { mesh: box, body: mujoco.mj_name2id(model, BODY_OBJ, payload.body) };
  }
  group.add(rig.arrow);
  return rig;
}

function disposeRig(rig) {
  rig.group.traverse((o) => {  // the Go2 meshes' geometries are shared between models: kept
    if (!o.userData.shared) o.geometry?.dispose();
    o.material?.dispose();
  });
}

/** Pose a rig's meshes from `data` (its model's MjData). */
function poseRig(rig, data) {
  const xpos = data.geom_xpos, xmat = data.geom_xmat;
  for (const [g, mesh] of rig.meshes) {
    setPose(mesh.matrix, xmat, 9 * g, xpos, 3 * g);
    mesh.matrixWorldNeedsUpdate = true;
  }
  const world = new THREE.Matrix4();
  for (const { mesh, body, local } of rig.bodyMeshes) {
    setPose(world, data.xmat, 9 * body, data.xpos, 3 * body);
    mesh.matrix.multiplyMatrices(world, local);
    mesh.matrixWorldNeedsUpdate = true;
  }
  if (rig.payload) {
    setPose(rig.payload.mesh.matrix, data.xmat, 9 * rig.payload.body, data.xpos, 3 * rig.payload.body);
    rig.payload.mesh.matrixWorldNeedsUpdate = true;
  }
}

export class View {
  /** Throws if WebGL is unavailable; the caller shows that and keeps simulating without a view. */
  constructor(canvas, quality = "medium") {
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color("#c9d3dc");
    this.scene.fog = new THREE.Fog("#c9d3dc", 6, 18);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.05, 60);
    this.camera.up.set(0, 0, 1);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.enableDamping = false;
    // above the floor: at most 84° from straight down to the horizon around the target, which itself stays
    // between 5 cm and 1 m up; close enough to see a foot, far enough to see the robot walk away
    Object.assign(this.controls, { maxPolarAngle: 0.467 * Math.PI, minDistance: 0.4, maxDistance: 6 });
    this.controls.addEventListener("change", () => {
      const t = this.controls.target;
      if (t.z < 0.05 || t.z > 1) t.z = Math.min(1, Math.max(0.05, t.z));
    });
    this.scene.add(new THREE.HemisphereLight("#ffffff", "#445566", 1.6));
    const sun = new THREE.DirectionalLight("#ffffff", 2.2);
    sun.position.set(2, -3, 5);
    sun.shadow.mapSize.set(1024, 1024);
    Object.assign(sun.shadow.camera, { left: -2, right: 2, top: 2, bottom: -2, near: 0.5, far: 12 });
    this.sun = sun;
    this.scene.add(sun, sun.target);
    const tex = checkerTexture();
    tex.repeat.set(FLOOR.size / FLOOR.tile, FLOOR.size / FLOOR.tile);
    this.floor = new THREE.Mesh(new THREE.PlaneGeometry(FLOOR.size, FLOOR.size), new THREE.MeshLambertMaterial({ map: tex }));
    this.floor.receiveShadow = true;
    this.scene.add(this.floor);
    this.rigs = [];
    this.raycaster = new THREE.Raycaster();
    this.setQuality(quality);
  }

  /** The WebGL renderer's name, as the driver reports it ("" if it does not). */
  rendererName() {
    const gl = this.renderer.getContext(), ext = gl.getExtension("WEBGL_debug_renderer_info");
    return String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER) ?? "");
  }

  /** The level "auto" starts at: low on a software renderer, high on a GPU. */
  autoLevel() {
    return SOFTWARE.test(this.rendererName()) ? "low" : "high";
  }

  /** `name` a level of QUALITY or "auto" (its start level); returns the level used. */
  setQuality(name) {
    const level = name === "auto" ? this.autoLevel() : name;
    const q = QUALITY[level];
    this.quality = level;
    this.renderer.setPixelRatio(q.scale ?? Math.min(2, Math.max(1.5, globalThis.devicePixelRatio || 1)));
    this.renderer.shadowMap.enabled = q.shadows;
    this.sun.castShadow = q.shadows;
    this.scene.traverse((o) => { if (o.material) o.material.needsUpdate = true; });  // shaders with/without shadows
    this.sized = null;
    return level;
  }

  /** Draw these robots (see buildRig; the data passed to draw() must be of the same models, in order). */
  setRigs(mujoco, specs) {
    for (const rig of this.rigs) {
      this.scene.remove(rig.group);
      disposeRig(rig);
    }
    this.rigs = specs.map((s) => buildRig(mujoco, s));
    for (const rig of this.rigs) this.scene.add(rig.group);
  }

  resize() {
    const c = this.renderer.domElement, w = c.clientWidth, h = c.clientHeight;
    if (w && h && (this.sized?.[0] !== w || this.sized?.[1] !== h)) {
      this.renderer.setSize(w, h, false);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
      this.sized = [w, h];
    }
  }

  /** Where rig `i`'s trunk is drawn: its qpos[0..2] plus the rig's offset (a Vector3). */
  trunkOf(i, qpos) {
    const o = this.rigs[i]?.offset ?? [0, 0];
    return new THREE.Vector3(qpos[0] + o[0], qpos[1] + o[1], qpos[2]);
  }

  /**
   * Pose every rig from `items` [{data, force: [fx, fy, fz] N or null}] (one per rig), follow `focus` [3]
   * (where the trunk, or the two, are drawn) with the camera, keeping the user's orbit; keep the floor under
   * the camera; render.
   */
  draw(items, focus) {
    this.resize();
    items.forEach(({ data, force }, i) => {
      const rig = this.rigs[i];
      if (!rig) return;
      poseRig(rig, data);
      if (force) aimArrow(rig.arrow, new THREE.Vector3(data.qpos[0], data.qpos[1], data.qpos[2]), force);
      else rig.arrow.visible = false;
    });
    const t = new THREE.Vector3(...focus);
    if (this.lastTrunk) {
      const delta = t.clone().sub(this.lastTrunk);
      delta.z = 0;
      this.camera.position.add(delta);
      this.controls.target.add(delta);
    }
    this.lastTrunk = t;
    this.sun.position.set(t.x + 2, t.y - 3, 5);
    this.sun.target.position.copy(t);
    this.controls.update();
    const c = this.controls.target;  // whole tiles, so the checkerboard stays put on the ground as it moves
    this.floor.position.set(Math.round(c.x / FLOOR.tile) * FLOOR.tile, Math.round(c.y / FLOOR.tile) * FLOOR.tile, 0);
    this.renderer.render(this.scene, this.camera);
  }

  /** The camera behind the robot at `trunkPos` [3] (start, reset, the ⟲ button). */
  home(trunkPos) {
    this.lastTrunk = null;
    this.camera.position.set(trunkPos[0] + HOME.back, trunkPos[1] + HOME.side, HOME.height);
    this.controls.target.set(trunkPos[0], trunkPos[1], HOME.targetZ);
    this.controls.update();
  }

  /** The ray under the pointer at client coordinates (x, y). */
  ray(x, y) {
    const r = this.renderer.domElement.getBoundingClientRect();
    this.raycaster.setFromCamera(new THREE.Vector2(((x - r.left) / r.width) * 2 - 1, -((y - r.top) / r.height) * 2 + 1), this.camera);
    return this.raycaster.ray;
  }

  /** The robot under client point (x, y): {rig, point [x, y, z] in the view's frame}, or null. */
  pick(x, y) {
    this.ray(x, y);
    const robots = this.rigs.flatMap((rig, i) => (rig.group.visible ? [[i, rig]] : []));
    let best = null;
    for (const [i, rig] of robots) {
      const parts = rig.group.children.filter((o) => o.userData.robot);
      const hit = this.raycaster.intersectObjects(parts, false)[0];
      if (hit && (!best || hit.distance < best.distance)) best = { rig: i, point: hit.point.toArray(), distance: hit.distance };
    }
    return best;
  }

  /** Where the pointer at client (x, y) meets the horizontal plane z = `z`: [x, y], or null (looking away). */
  onPlane(x, y, z) {
    const p = this.ray(x, y).intersectPlane(new THREE.Plane(new THREE.Vector3(0, 0, 1), -z), new THREE.Vector3());
    return p ? [p.x, p.y] : null;
  }

  /** A point of the view's frame [3] in client coordinates [x, y] (CSS px), for labels and the test. */
  toScreen(p) {
    const v = new THREE.Vector3(...p).project(this.camera), r = this.renderer.domElement.getBoundingClientRect();
    return [r.left + ((v.x + 1) / 2) * r.width, r.top + ((1 - v.y) / 2) * r.height];
  }

  /** Camera, floor, arrow and renderer facts for the test. */
  facts() {
    const c = this.renderer.domElement, rig = this.rigs[0];
    return { look: rig?.look ?? null, rigs: this.rigs.length, body_meshes: rig?.bodyMeshes.length ?? 0, drawn_geoms: rig?.meshes.length ?? 0,
      camera_z: this.camera.position.z, target_z: this.controls.target.z, target: this.controls.target.toArray(),
      camera: this.camera.position.toArray(),
      distance: this.camera.position.distanceTo(this.controls.target), quality: this.quality, renderer: this.rendererName(),
      shadows: this.renderer.shadowMap.enabled, pixel_ratio: this.renderer.getPixelRatio(), buffer: [c.width, c.height],
      floor: { center: this.floor.position.toArray(), size: FLOOR.size, fog_far: this.scene.fog.far },
      arrows: this.rigs.map((r) => ({ visible: r.arrow.visible, length: r.arrow.userData.length, force_n: r.arrow.userData.force_n,
        head: r.arrow.userData.head.visible })) };
  }
}

/**
 * web/meshes.mjs's file (an ArrayBuffer) -> {header, geoms, geometry: {mesh name: BufferGeometry}}; throws
 * naming the file and what is wrong.
 */
export function parseMeshes(buf, where = "assets/go2_meshes.bin") {
  const bad = (m) => new Error(`${where}: ${m} (rebuild it: make web-deps, then make demo)`);
  if (buf.byteLength < 8) throw bad("too short");
  const n = new DataView(buf).getUint32(0, true);
  let header;
  try {
    header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  } catch (e) {
    throw bad(`header is not JSON (${e.message})`);
  }
  if (!Array.isArray(header.meshes) || !Array.isArray(header.geoms)) throw bad("header has no meshes or geoms list");
  const base = 4 + n, geometry = {};
  for (const m of header.meshes) {
    const end = base + m.offset_idx + 2 * 3 * m.triangles;
    if (end > buf.byteLength) throw bad(`mesh ${m.name} runs past the end of the file`);
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(buf, base + m.offset_pos, 3 * m.vertices), 3));
    g.setAttribute("normal", new THREE.BufferAttribute(new Int8Array(buf, base + m.offset_nrm, 3 * m.vertices), 3, true));
    g.setIndex(new THREE.BufferAttribute(new Uint16Array(buf, base + m.offset_idx, 3 * m.triangles), 1));
    geometry[m.name] = g;
  }
  for (const g of header.geoms) if (!geometry[g.mesh]) throw bad(`geom on ${g.body} names mesh ${g.mesh}, which the file lacks`);
  return { header, geoms: header.geoms, geometry };
}
