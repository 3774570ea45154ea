// Plays the animation.glb embedded in this page (base64 in #psi-glb) with three.js.
//
// #psi-animation holds { name, fps, firstFrame, frames }. Frame k (0 … frames − 1) is at
// k / fps seconds and is labelled with its number, firstFrame + k, and psi's t = k / (frames − 1).
// `#frame=N` (a frame number) opens paused at that frame; when it is drawn, the body gets
// data-frame="N" (the page's tests wait for it).

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const config = JSON.parse(document.getElementById('psi-animation').textContent);
const last = Math.max(config.frames - 1, 0);
const ui = {
  view: document.getElementById('view'),
  name: document.getElementById('name'),
  play: document.getElementById('play'),
  frame: document.getElementById('frame'),
  label: document.getElementById('label'),
  message: document.getElementById('message'),
};
ui.name.textContent = config.name;
ui.name.title = config.name;
ui.frame.max = String(last);

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
ui.view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d1f24);
const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 100);
scene.add(camera);
scene.add(new THREE.HemisphereLight(0xf2f4ff, 0x3a3530, 1.6));
const headlight = new THREE.DirectionalLight(0xffffff, 2.2);
headlight.position.set(0.4, 0.6, 1);
camera.add(headlight);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = true;

let mixer = null;
let action = null;
let time = 0;
let playing = false;
const timer = new THREE.Timer();
timer.connect(document);

function fail(what) {
  ui.message.textContent = what;
  document.body.dataset.error = what;
}

function resize() {
  const w = ui.view.clientWidth || 1;
  const h = ui.view.clientHeight || 1;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

function bytesOf(text) {
  text = text.trim();
  if (Uint8Array.fromBase64) return Uint8Array.fromBase64(text);
  const binary = atob(text);
  const out = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) out[i] = binary.charCodeAt(i);
  return out;
}

// The frame at `time` (nearest), and its label.
function frameIndex() {
  return Math.min(last, Math.max(0, Math.round(time * config.fps)));
}
function showLabel() {
  const k = frameIndex();
  const t = last > 0 ? k / last : 0;
  ui.frame.value = String(k);
  ui.label.textContent = `frame ${config.firstFrame + k} · t = ${t.toFixed(3)}`;
  ui.play.textContent = playing ? 'Pause' : 'Play';
}

function setPlaying(on) {
  playing = on && last > 0;
  if (playing && frameIndex() === last) time = 0;
  timer.update();
  showLabel();
}

function goTo(k) {
  time = Math.min(last, Math.max(0, k)) / config.fps;
  setPlaying(false);
}

// `#frame=N` as a frame index, or null.
function hashFrame() {
  const m = /(?:^#|&)frame=(-?\d+)/.exec(window.location.hash);
  return m ? Number(m[1]) - config.firstFrame : null;
}

let drawnFrame = null;
function tick(timestamp) {
  timer.update(timestamp);
  const dt = timer.getDelta();
  if (playing) {
    time += dt;
    const end = last / config.fps;
    if (time > end) time = end > 0 ? time % end : 0;
  }
  if (mixer) {
    // The viewer loops by itself: the clip plays once and holds its ends, so the last frame
    // (whose key time is rounded to f32) never wraps round to the first.
    action.paused = false;
    action.enabled = true;
    mixer.setTime(Math.min(time, action.getClip().duration));
  }
  controls.update();
  renderer.render(scene, camera);
  if (playing) {
    showLabel();
  } else {
    const shown = config.firstFrame + frameIndex();
    if (shown !== drawnFrame) {
      drawnFrame = shown;
      document.body.dataset.frame = String(shown);
    }
  }
}

// The bounds of every frame: for each morph target, the reference's bounds moved by the
// target's bounds (both stated by the glTF accessors), in world space.
function animationBox(gltf) {
  const json = gltf.parser.json;
  const primitive = json.meshes[0].primitives[0];
  const base = json.accessors[primitive.attributes.POSITION];
  const at = (a, b) => new THREE.Vector3(a[0] + b[0], a[1] + b[1], a[2] + b[2]);
  const box = new THREE.Box3(at(base.min, [0, 0, 0]), at(base.max, [0, 0, 0]));
  for (const target of primitive.targets || []) {
    const delta = json.accessors[target.POSITION];
    box.union(new THREE.Box3(at(base.min, delta.min), at(base.max, delta.max)));
  }
  gltf.scene.updateMatrixWorld(true);
  let mesh = null;
  gltf.scene.traverse((o) => { if (o.isMesh && mesh === null) mesh = o; });
  return mesh ? box.applyMatrix4(mesh.matrixWorld) : box;
}

function frameCamera(box) {
  if (box.isEmpty()) return;
  const center = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
  const distance = radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2));
  camera.near = distance / 100;
  camera.far = distance * 100;
  camera.position.copy(center).add(new THREE.Vector3(0.35, 0.2, 1).normalize().multiplyScalar(distance));
  camera.updateProjectionMatrix();
  controls.target.copy(center);
  controls.update();
}

function loaded(gltf) {
  scene.add(gltf.scene);
  frameCamera(animationBox(gltf));
  if (gltf.animations.length > 0) {
    mixer = new THREE.AnimationMixer(gltf.scene);
    action = mixer.clipAction(gltf.animations[0]);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    action.play();
  }
  ui.play.addEventListener('click', () => setPlaying(!playing));
  ui.frame.addEventListener('input', () => goTo(Number(ui.frame.value)));
  ui.frame.addEventListener('change', () => {
    history.replaceState(null, '', `#frame=${config.firstFrame + frameIndex()}`);
  });
  window.addEventListener('hashchange', () => {
    const k = hashFrame();
    if (k !== null) goTo(k);
  });
  window.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLButtonElement) return;
    if (e.key === ' ') { setPlaying(!playing); e.preventDefault(); }
    else if (e.key === 'ArrowRight') { goTo(frameIndex() + 1); e.preventDefault(); }
    else if (e.key === 'ArrowLeft') { goTo(frameIndex() - 1); e.preventDefault(); }
  });
  const k = hashFrame();
  if (k === null) {
    setPlaying(true);
  } else {
    goTo(k);
  }
  renderer.setAnimationLoop(tick);
}

try {
  const bytes = bytesOf(document.getElementById('psi-glb').textContent);
  new GLTFLoader().parse(bytes.buffer, '', loaded, (e) => fail(`cannot read the animation: ${e.message || e}`));
} catch (e) {
  fail(`cannot read the animation: ${e.message || e}`);
}
