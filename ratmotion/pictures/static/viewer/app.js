// ratmotion viewer: the scene, its switches and the motion slider (an ES module; see boot.js).
//
// Data (<script type="application/json" id="ratmotion-data">): the objects as base64 GLB
// meshes, the body's matrices at the sampled parameter values (row-major 4 x 4, the usual
// [[R, x], [0, 1]] form of ratmotion's weight-first matrices), the contact witness.
// Z is up.  State for tests and scripts: window.ratmotionViewer = {ready, errors, objects,
// names, frames, setFrame(i), frame(), bodyMatrix(), render(), setVisible(name, on)}.
import * as THREE from "three";
import {OrbitControls} from "three/addons/controls/OrbitControls.js";
import {GLTFLoader} from "three/addons/loaders/GLTFLoader.js";

const data = JSON.parse(document.getElementById("ratmotion-data").textContent);
const state = window.ratmotionViewer;
const status = document.getElementById("status");

const OBSTACLE_OPACITY = 0.22;
const COLORS = {obstacle: 0x9a9a9a, hit: 0xd0101a, body: 0xe8790c, swept: 0x3b7fd9,
  witness: 0xd0101a, path: 0x303030, workspace: 0x8a8a8a};

function bytes(b64) {
  const bin = atob(b64);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) {
    out[i] = bin.charCodeAt(i);
  }
  return out.buffer;
}

const loader = new GLTFLoader();
function parseGLB(b64) {
  return new Promise((resolve, reject) => loader.parse(bytes(b64), "", resolve, reject));
}

function material(color, opacity) {
  return new THREE.MeshLambertMaterial({color,
    side: THREE.DoubleSide, transparent: opacity < 1, opacity, depthWrite: opacity >= 1,
    polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1});
}

// every mesh of a loaded glTF scene, with the material given and crisp edges
function dress(root, mat, edgeColor) {
  root.traverse((o) => {
    if (o.isMesh) {
      o.material = mat;
      if (edgeColor !== null) {
        const edges = new THREE.LineSegments(new THREE.EdgesGeometry(o.geometry, 25),
          new THREE.LineBasicMaterial({color: edgeColor, transparent: true, opacity: 0.5}));
        edges.name = "edges";
        o.add(edges);
      }
    }
  });
  return root;
}

function matrix4(rowMajor) {
  const m = new THREE.Matrix4();
  m.set(...rowMajor);
  return m;
}

let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
} catch (e) {
  state.record("WebGL is not available: " + (e.message || e));
}
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf2f2f2);
const camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, 0.01, 1000);
camera.up.set(0, 0, 1);
scene.add(camera);
scene.add(new THREE.HemisphereLight(0xffffff, 0x555555, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(0.4, 0.6, 1.0);
camera.add(sun);  // the light comes from the viewer

const objects = {};
const frames = data.frames;
const n = frames.matrices.length;
let current = 0;
let body = null;

async function build() {
  // obstacles, one child each (named "obstacle K"), the one hit by the witness tinted on demand
  const obstacles = new THREE.Group();
  obstacles.name = "obstacles";
  const obstacleMaterials = [];
  for (const [k, glb] of data.obstacles.entries()) {
    const gltf = await parseGLB(glb);
    const mat = material(COLORS.obstacle, OBSTACLE_OPACITY);
    obstacleMaterials.push(mat);
    const o = dress(gltf.scene, mat, 0x505050);
    o.name = "obstacle " + k;
    obstacles.add(o);
  }
  objects.obstacles = obstacles;
  // the body: its matrix is the motion's at the current frame
  body = new THREE.Group();
  body.name = "body";
  body.matrixAutoUpdate = false;
  const bodyGltf = await parseGLB(data.body);
  body.add(dress(bodyGltf.scene, material(COLORS.body, 1.0), 0x6b3300));
  objects.body = body;
  // the reference point's path
  if (n > 1) {
    const pts = frames.matrices.map((m) => new THREE.Vector3(m[3], m[7], m[11]));
    const path = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts),
      new THREE.LineDashedMaterial({color: COLORS.path, dashSize: 1, gapSize: 0.5}));
    path.name = "path";
    objects.path = path;
  }
  if (data.swept) {
    const gltf = await parseGLB(data.swept);
    const swept = dress(gltf.scene, material(COLORS.swept, 0.3), null);
    swept.name = "swept";
    objects.swept = swept;
  }
  if (data.witness) {
    const w = data.witness;
    const group = new THREE.Group();
    group.name = "witness";
    if (w.matrix) {
      const ghost = dress((await parseGLB(data.body)).scene, material(COLORS.witness, 0.6), null);
      ghost.matrixAutoUpdate = false;
      ghost.matrix.copy(matrix4(w.matrix));
      group.add(ghost);
    }
    const r = data.size * 0.012;
    for (const p of w.points || []) {
      const dot = new THREE.Mesh(new THREE.SphereGeometry(r, 16, 12), material(COLORS.witness, 1.0));
      dot.position.set(p[0], p[1], p[2]);
      group.add(dot);
    }
    if (w.obstacle !== null && w.obstacle !== undefined && obstacleMaterials[w.obstacle]) {
      const hit = obstacleMaterials[w.obstacle];
      state.tintHit = (on) => {
        hit.color.setHex(on ? COLORS.hit : COLORS.obstacle);
        hit.opacity = on ? 0.6 : OBSTACLE_OPACITY;
      };
    }
    objects.witness = group;
  }
  if (data.bounds) {
    const [lo, hi] = data.bounds;
    const box = new THREE.Box3(new THREE.Vector3(...lo), new THREE.Vector3(...hi));
    const helper = new THREE.Box3Helper(box, COLORS.workspace);
    helper.name = "workspace";
    objects.workspace = helper;
  }
  for (const o of Object.values(objects)) {
    scene.add(o);
  }
  if (objects.path) {
    objects.path.computeLineDistances();
    objects.path.material.dashSize = data.size * 0.02;
    objects.path.material.gapSize = data.size * 0.012;
  }
  if (state.tintHit) {
    state.tintHit(true);
  }
}

function frameTo(i) {
  current = Math.max(0, Math.min(n - 1, Math.round(i)));
  body.matrix.copy(matrix4(frames.matrices[current]));
  body.matrixWorldNeedsUpdate = true;
  const slider = document.getElementById("frame");
  if (Number(slider.value) !== current) {
    slider.value = String(current);
  }
  document.getElementById("time").textContent =
    "t = " + frames.times[current].toFixed(3) + " of " + frames.times[n - 1].toFixed(3);
}

let quiet = false;  // the self-test draws only when it reads pixels
function render() {
  if (renderer && !quiet) {
    renderer.render(scene, camera);
  }
}

function frameView() {
  const box = new THREE.Box3();
  for (const name of ["obstacles", "body", "path", "swept", "workspace"]) {
    if (objects[name]) {
      box.expandByObject(objects[name]);
    }
  }
  if (data.focus) {  // the scene's bounds as given (the obstacles may be far larger)
    box.set(new THREE.Vector3(...data.focus[0]), new THREE.Vector3(...data.focus[1]));
  }
  const centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
  const dir = new THREE.Vector3(1.0, -1.4, 0.9).normalize();
  const dist = radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  camera.position.copy(centre).addScaledVector(dir, dist);
  camera.near = dist / 200;
  camera.far = dist * 20;
  camera.updateProjectionMatrix();
  camera.lookAt(centre);
  return centre;
}

function toggles() {
  const box = document.getElementById("toggles");
  const labels = {obstacles: "obstacles", body: "body", path: "reference path",
    swept: "swept volume", witness: "contact witness", workspace: "workspace"};
  for (const name of Object.keys(objects)) {
    const label = document.createElement("label");
    const input = document.createElement("input");
    input.type = "checkbox";
    input.checked = true;
    input.id = "show-" + name;
    input.addEventListener("change", () => {
      objects[name].visible = input.checked;
      if (name === "witness" && state.tintHit) {
        state.tintHit(input.checked);
      }
      render();
    });
    label.appendChild(input);
    label.appendChild(document.createTextNode(" " + labels[name]));
    box.appendChild(label);
  }
}

let playing = null;
function play() {
  const button = document.getElementById("play");
  if (playing !== null) {
    cancelAnimationFrame(playing);
    playing = null;
    button.textContent = "play";
    return;
  }
  button.textContent = "pause";
  const seconds = data.playback;
  const t0 = performance.now() - (current / Math.max(n - 1, 1)) * seconds * 1000;
  const step = (now) => {
    const u = ((now - t0) / 1000 / seconds) % 1;
    frameTo(u * (n - 1));
    render();
    playing = requestAnimationFrame(step);
  };
  playing = requestAnimationFrame(step);
}

await build();
toggles();
const slider = document.getElementById("frame");
slider.max = String(n - 1);
slider.addEventListener("input", () => {
  frameTo(Number(slider.value));
  render();
});
document.getElementById("play").addEventListener("click", play);
frameTo(0);
const centre = frameView();
if (renderer) {
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(window.innerWidth, window.innerHeight);
  document.body.appendChild(renderer.domElement);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.update();
  controls.addEventListener("change", render);
  window.addEventListener("resize", () => {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
    render();
  });
}
render();

Object.assign(state, {
  objects,
  names: Object.keys(objects),
  frames: n,
  renderer,
  camera,
  scene,
  setFrame(i) {
    frameTo(i);
    render();
  },
  frame: () => current,
  bodyMatrix() {  // row-major 4 x 4
    const e = body.matrix.elements;  // column-major
    return [e[0], e[4], e[8], e[12], e[1], e[5], e[9], e[13], e[2], e[6], e[10], e[14],
      e[3], e[7], e[11], e[15]];
  },
  setVisible(name, on) {
    const input = document.getElementById("show-" + name);
    if (input && input.checked !== on) {
      input.click();
    }
  },
  render,
});
state.ready = true;
status.textContent = "";
status.className = "";

// ---- #selftest: the checks a test runs in a real browser; the verdict goes into the page
function maxDiff(a, b) {
  let d = 0;
  for (let i = 0; i < a.length; i++) {
    d = Math.max(d, Math.abs(a[i] - b[i]));
  }
  return d;
}

function bodyPixels() {  // count and centroid (css pixels, from the top left) of body-coloured pixels
  renderer.render(scene, camera);
  const gl = renderer.getContext();
  const w = gl.drawingBufferWidth;
  const h = gl.drawingBufferHeight;
  const px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  let count = 0;
  let sx = 0;
  let sy = 0;
  for (let y = 0; y < h; y++) {
    for (let x = 0; x < w; x++) {
      const k = 4 * (y * w + x);
      const r = px[k];
      const g = px[k + 1];
      const b = px[k + 2];
      if (r > 110 && r - b > 80 && r > g + 25 && g > b + 10) {
        count++;
        sx += x;
        sy += h - 1 - y;
      }
    }
  }
  const scale = w / window.innerWidth;
  return {count, x: count ? sx / count / scale : null, y: count ? sy / count / scale : null};
}

function projectedBox() {  // the body's world box projected to css pixels [x0, y0, x1, y1]
  scene.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(body);
  let x0 = Infinity;
  let y0 = Infinity;
  let x1 = -Infinity;
  let y1 = -Infinity;
  for (let c = 0; c < 8; c++) {
    const p = new THREE.Vector3(c & 1 ? box.max.x : box.min.x, c & 2 ? box.max.y : box.min.y,
      c & 4 ? box.max.z : box.min.z).project(camera);
    const x = (p.x + 1) / 2 * window.innerWidth;
    const y = (1 - p.y) / 2 * window.innerHeight;
    x0 = Math.min(x0, x);
    y0 = Math.min(y0, y);
    x1 = Math.max(x1, x);
    y1 = Math.max(y1, y);
  }
  return [x0, y0, x1, y1];
}

function selftest() {
  quiet = true;
  const r = {names: Object.keys(objects), expected: data.expected, frames: n, webgl: !!renderer};
  r.children = {obstacles: objects.obstacles.children.map((o) => o.name)};
  const setSlider = (i) => {
    slider.value = String(i);
    slider.dispatchEvent(new Event("input", {bubbles: true}));
  };
  setSlider(0);
  const m0 = state.bodyMatrix();
  r.time0 = document.getElementById("time").textContent;
  const mid = Math.floor((n - 1) / 2);
  setSlider(mid);
  r.matrixErrorMid = maxDiff(state.bodyMatrix(), frames.matrices[mid]);
  setSlider(n - 1);
  const m1 = state.bodyMatrix();
  r.timeLast = document.getElementById("time").textContent;
  r.matrixError0 = maxDiff(m0, frames.matrices[0]);
  r.matrixErrorLast = maxDiff(m1, frames.matrices[n - 1]);
  r.moved = Math.hypot(m1[3] - m0[3], m1[7] - m0[7], m1[11] - m0[11]);
  r.sliderMax = Number(slider.max);
  // the switches: each checkbox hides and shows its object
  r.switches = {};
  for (const name of Object.keys(objects)) {
    const input = document.getElementById("show-" + name);
    input.click();
    const hidden = objects[name].visible === false;
    input.click();
    r.switches[name] = hidden && objects[name].visible === true;
  }
  if (renderer) {  // the body alone on the screen, at the first and the last frame
    for (const name of Object.keys(objects)) {
      state.setVisible(name, name === "body");
    }
    setSlider(0);
    r.first = bodyPixels();
    r.firstBox = projectedBox();
    setSlider(n - 1);
    r.last = bodyPixels();
    r.lastBox = projectedBox();
    state.setVisible("body", false);
    r.hidden = bodyPixels();
    for (const name of Object.keys(objects)) {
      state.setVisible(name, true);
    }
    setSlider(0);
  }
  r.errors = state.errors.slice();
  quiet = false;
  const pre = document.createElement("pre");
  pre.id = "selftest";
  pre.textContent = JSON.stringify(r);
  document.body.appendChild(pre);
}

if (window.location.hash === "#selftest") {
  try {
    selftest();
  } catch (e) {
    state.record("selftest: " + (e.stack || e.message || e));
    const pre = document.createElement("pre");
    pre.id = "selftest";
    pre.textContent = JSON.stringify({errors: state.errors});
    document.body.appendChild(pre);
  }
}
