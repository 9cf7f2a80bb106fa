// three.js view of a MuJoCo model: one mesh per geom of the visual (1) and collision (3) groups and the
// floor, posed from MjData's geom_xpos / geom_xmat every frame; MuJoCo's z-up world is kept as it is.
// The camera follows the trunk, stays above the floor and has a home; the quality level trades shadows and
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
    this.arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 1, 0), new THREE.Vector3(), 0.45, 0xd62828, 0.12, 0.07);
    this.arrow.visible = false;
    this.scene.add(this.arrow);
    this.group = null;
    this.meshes = [];
    this.bodyMeshes = [];
    this.look = "spheres";
    this.setQuality(quality);
  }

  /** The WebGL renderer's name, as the driver reports it ("" if it does not). */
  rendererName() {
    const gl = this.renderer.getContext(), ext = gl.getExtension("WEBGL_debug_renderer_info");
    return String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER) ?? "");
  }

  /** `name` a level of QUALITY or "auto"; returns the level used. */
  setQuality(name) {
    const level = name === "auto" ? (SOFTWARE.test(this.rendererName()) ? "low" : "high") : name;
    const q = QUALITY[level];
    this.quality = level;
    this.renderer.setPixelRatio(q.scale ?? Math.min(2, Math.max(1.5, globalThis.devicePixelRatio || 1)));
    this.renderer.shadowMap.enabled = q.shadows;
    this.sun.castShadow = q.shadows;
    this.scene.traverse((o) => { if (o.material) o.material.needsUpdate = true; });  // shaders with/without shadows
    this.sized = null;
    return level;
  }

  /**
   * Draw `model` (an MjModel; the data passed to draw() must be of the same model): its geoms, collision
   * spheres see-through except `solid` (geom names, the feet); `payload` {body, size [3], kg}: a box on it.
   * `meshes` (see parseMeshes) and `look` "meshes": the Go2's meshes on the robot's bodies instead of the
   * robot's own geoms (the floor and terrain stay); "spheres": the simulated geoms.
   */
  setModel(mujoco, model, solid = [], payload = null, meshes = null, look = "meshes") {
    if (this.group) {
      this.scene.remove(this.group);
      this.group.traverse((o) => {  // the Go2 meshes' geometries are shared between models: kept
        if (!o.userData.shared) o.geometry?.dispose();
        o.material?.map?.dispose();
        o.material?.dispose();
      });
    }
    this.group = new THREE.Group();
    this.meshes = [];
    const size = model.geom_size, rgba = model.geom_rgba, types = model.geom_type, groups = model.geom_group;
    const drawMeshes = !!meshes && look === "meshes";
    this.look = drawMeshes ? "meshes" : "spheres";
    for (let g = 0; g < model.ngeom; g++) {
      if (!SHOWN_GROUPS.has(groups[g]) || (drawMeshes && groups[g] !== 0)) continue;
      const type = types[g];
      let mesh;
      if (type === GEOM.PLANE) {
        const tex = checkerTexture();
        tex.repeat.set(40, 40);
        mesh = new THREE.Mesh(new THREE.PlaneGeometry(40, 40), new THREE.MeshLambertMaterial({ map: tex }));
        mesh.receiveShadow = true;
      } else {
        const geo = geometryFor(type, [size[3 * g], size[3 * g + 1], size[3 * g + 2]]);
        if (!geo) continue;
        const color = new THREE.Color(rgba[4 * g], rgba[4 * g + 1], rgba[4 * g + 2]);
        const ghost = groups[g] === 3 && !solid.includes(mujoco.mj_id2name(model, GEOM_OBJ, g));
        mesh = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color, roughness: 0.55, metalness: 0.1,
          transparent: ghost, opacity: ghost ? 0.25 : 1, depthWrite: !ghost }));
        mesh.castShadow = !ghost;
        mesh.receiveShadow = groups[g] === 0;  // terrain steps
      }
      mesh.matrixAutoUpdate = false;
      this.group.add(mesh);
      this.meshes.push([g, mesh]);
    }
    this.bodyMeshes = [];
    if (drawMeshes) {
      for (const g of meshes.geoms) {
        const body = mujoco.mj_name2id(model, BODY_OBJ, BODY_NAMES[g.body] ?? g.body);
        if (body < 0) throw new Error(`assets/go2_meshes.bin: the model has no body "${g.body}" to draw mesh ${g.mesh} on`);
        const mesh = new THREE.Mesh(meshes.geometry[g.mesh], new THREE.MeshStandardMaterial({
          color: new THREE.Color(g.rgba[0], g.rgba[1], g.rgba[2]), roughness: 0.6, metalness: 0.15 }));
        const [w, x, y, z] = g.quat;
        const local = new THREE.Matrix4().compose(new THREE.Vector3(...g.pos), new THREE.Quaternion(x, y, z, w), new THREE.Vector3(1, 1, 1));
        mesh.castShadow = true;
        mesh.matrixAutoUpdate = false;
        mesh.userData.shared = true;
        this.group.add(mesh);
        this.bodyMeshes.push({ mesh, body, local });
      }
    }
    this.payload = null;
    if (payload) {  // a visual only: the physics adds the mass to the trunk (vs_paper.sim2sim's payload scenario)
      const [sx, sy, sz] = payload.size;
      const box = new THREE.Mesh(new THREE.BoxGeometry(2 * sx, 2 * sy, 2 * sz).translate(0, 0, 0.057 + sz),
        new THREE.MeshStandardMaterial({ color: "#d9480f", roughness: 0.7 }));
      box.castShadow = true;
      box.matrixAutoUpdate = false;
      this.group.add(box);
      this.payload = { mesh: box, body: mujoco.mj_name2id(model, BODY_OBJ, payload.body) };
    }
    this.scene.add(this.group);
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

  /** Pose every mesh from `data`; follow the trunk (`trunkPos` [3]); `push` [fx, fy, fz] N or null. */
  draw(data, trunkPos, push) {
    this.resize();
    const xpos = data.geom_xpos, xmat = data.geom_xmat;
    for (const [g, mesh] of this.meshes) {
      setPose(mesh.matrix, xmat, 9 * g, xpos, 3 * g);
      mesh.matrixWorldNeedsUpdate = true;
    }
    const world = new THREE.Matrix4();
    for (const { mesh, body, local } of this.bodyMeshes) {
      setPose(world, data.xmat, 9 * body, data.xpos, 3 * body);
      mesh.matrix.multiplyMatrices(world, local);
      mesh.matrixWorldNeedsUpdate = true;
    }
    if (this.payload) {
      setPose(this.payload.mesh.matrix, data.xmat, 9 * this.payload.body, data.xpos, 3 * this.payload.body);
      this.payload.mesh.matrixWorldNeedsUpdate = true;
    }
    const t = new THREE.Vector3(trunkPos[0], trunkPos[1], trunkPos[2]);
    if (this.lastTrunk) {  // move the camera with the robot, keep the user's orbit
      const delta = t.clone().sub(this.lastTrunk);
      delta.z = 0;
      this.camera.position.add(delta);
      this.controls.target.add(delta);
    }
    this.lastTrunk = t;
    this.sun.position.set(t.x + 2, t.y - 3, 5);
    this.sun.target.position.copy(t);
    this.controls.update();
    if (push) {
      const dir = new THREE.Vector3(push[0], push[1], push[2]).normalize();
      this.arrow.position.copy(t.clone().sub(dir.clone().multiplyScalar(0.62)));
      this.arrow.setDirection(dir);
      this.arrow.visible = true;
    } else {
      this.arrow.visible = false;
    }
    this.renderer.render(this.scene, this.camera);
  }

  /** The camera behind the robot at `trunkPos` [3] (start, reset, the ⟲ button). */
  home(trunkPos) {
    this.lastTrunk = null;
    this.camera.position.set(trunkPos[0] + HOME.back, trunkPos[1] + HOME.side, HOME.height);
    this.controls.target.set(trunkPos[0], trunkPos[1], HOME.targetZ);
    this.controls.update();
  }

  /** Camera and renderer facts for the test. */
  facts() {
    const c = this.renderer.domElement;
    return { look: this.look, body_meshes: this.bodyMeshes.length, drawn_geoms: this.meshes.length, camera_z: this.camera.position.z, target_z: this.controls.target.z,
      distance: this.camera.position.distanceTo(this.controls.target), quality: this.quality, renderer: this.rendererName(),
      shadows: this.renderer.shadowMap.enabled, pixel_ratio: this.renderer.getPixelRatio(), buffer: [c.width, c.height] };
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
