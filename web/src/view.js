// three.js view of a MuJoCo model: one mesh per geom of the visual (1) and collision (3) groups and the
// floor, posed from MjData's geom_xpos / geom_xmat every frame; MuJoCo's z-up world is kept as it is.

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const GEOM = { PLANE: 0, SPHERE: 2, CAPSULE: 3, ELLIPSOID: 4, CYLINDER: 5, BOX: 6 };
const GEOM_OBJ = 5;  // mjOBJ_GEOM
const SHOWN_GROUPS = new Set([0, 1, 3]);  // as vs_paper.sim2sim's clips: floor, visual and collision geoms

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

export class View {
  /**
   * `model`: an MjModel of the robot; collision spheres are drawn see-through except `solid` (geom names,
   * the feet). Throws if WebGL is unavailable; the caller shows that and keeps simulating without a view.
   */
  constructor(canvas, mujoco, model, solid = []) {
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(globalThis.devicePixelRatio || 1, 2));
    this.renderer.shadowMap.enabled = true;
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color("#c9d3dc");
    this.scene.fog = new THREE.Fog("#c9d3dc", 6, 18);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.05, 60);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(1.1, -1.4, 0.7);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.set(0, 0, 0.28);
    this.controls.enableDamping = false;
    this.scene.add(new THREE.HemisphereLight("#ffffff", "#445566", 1.6));
    const sun = new THREE.DirectionalLight("#ffffff", 2.2);
    sun.position.set(2, -3, 5);
    sun.castShadow = true;
    sun.shadow.mapSize.set(1024, 1024);
    Object.assign(sun.shadow.camera, { left: -2, right: 2, top: 2, bottom: -2, near: 0.5, far: 12 });
    this.sun = sun;
    this.scene.add(sun, sun.target);
    this.meshes = [];
    const size = model.geom_size, rgba = model.geom_rgba, types = model.geom_type, groups = model.geom_group;
    for (let g = 0; g < model.ngeom; g++) {
      if (!SHOWN_GROUPS.has(groups[g])) continue;
      const type = types[g];
      let mesh;
      if (type === GEOM.PLANE) {
        const tex = checkerTexture();
        tex.repeat.set(40, 40);
        mesh = new THREE.Mesh(new THREE.PlaneGeometry(40, 40), new THREE.MeshStandardMaterial({ map: tex, roughness: 0.9 }));
        mesh.receiveShadow = true;
      } else {
        const geo = geometryFor(type, [size[3 * g], size[3 * g + 1], size[3 * g + 2]]);
        if (!geo) continue;
        const color = new THREE.Color(rgba[4 * g], rgba[4 * g + 1], rgba[4 * g + 2]);
        const ghost = groups[g] === 3 && !solid.includes(mujoco.mj_id2name(model, GEOM_OBJ, g));
        mesh = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color, roughness: 0.55, metalness: 0.1,
          transparent: ghost, opacity: ghost ? 0.25 : 1, depthWrite: !ghost }));
        mesh.castShadow = !ghost;
      }
      mesh.matrixAutoUpdate = false;
      this.scene.add(mesh);
      this.meshes.push([g, mesh]);
    }
    this.arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 1, 0), new THREE.Vector3(), 0.45, 0xd62828, 0.12, 0.07);
    this.arrow.visible = false;
    this.scene.add(this.arrow);
    this.lastTrunk = null;
  }

  resize() {
    const c = this.renderer.domElement, w = c.clientWidth, h = c.clientHeight;
    if (w && h && (c.width !== Math.round(w * this.renderer.getPixelRatio()) || this.camera.aspect !== w / h)) {
      this.renderer.setSize(w, h, false);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
    }
  }

  /** Pose every mesh from `data`; follow the trunk (`trunkPos` [3]); `push` [fx, fy, fz] N or null. */
  draw(data, trunkPos, push) {
    this.resize();
    const xpos = data.geom_xpos, xmat = data.geom_xmat;
    for (const [g, mesh] of this.meshes) {
      const p = 3 * g, r = 9 * g;
      mesh.matrix.set(
        xmat[r], xmat[r + 1], xmat[r + 2], xpos[p],
        xmat[r + 3], xmat[r + 4], xmat[r + 5], xpos[p + 1],
        xmat[r + 6], xmat[r + 7], xmat[r + 8], xpos[p + 2],
        0, 0, 0, 1);
      mesh.matrixWorldNeedsUpdate = true;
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
      const f = new THREE.Vector3(push[0], push[1], push[2]);
      const dir = f.clone().normalize();
      this.arrow.position.copy(t.clone().sub(dir.clone().multiplyScalar(0.62)));
      this.arrow.setDirection(dir);
      this.arrow.visible = true;
    } else {
      this.arrow.visible = false;
    }
    this.renderer.render(this.scene, this.camera);
  }

  /** After a reset: put the camera back behind the start. */
  home(trunkPos) {
    this.lastTrunk = null;
    this.camera.position.set(trunkPos[0] + 1.1, trunkPos[1] - 1.4, 0.7);
    this.controls.target.set(trunkPos[0], trunkPos[1], 0.28);
  }
}
