// fxr view's page: the video, the character animated by its glb's own
// animation (three.js AnimationMixer at the video's time: the morph weights
// and the head rotation fxr retarget wrote), the weight curves with a cursor,
// and the most active shapes at the current frame. The data come from
// data.js (window.FXR_VIEW, written by `fxr view`).
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

const errors = [];
window.addEventListener('error', (e) => errors.push(String(e.message || e)));
window.addEventListener('unhandledrejection', (e) => errors.push(String(e.reason)));
const consoleError = console.error.bind(console);
console.error = (...a) => { errors.push(a.map(String).join(' ')); consoleError(...a); };
const marks = { script: performance.now() };  // ms since navigation

const data = window.FXR_VIEW;
const $ = (id) => document.getElementById(id);
const frames = data.times.length;
const query = new URLSearchParams(location.search);
const wanted = query.has('frame') ? Math.max(0, Math.min(frames - 1, parseInt(query.get('frame'), 10) || 0)) : null;
$('title').textContent = `fxr view: ${data.title} (${frames} frames, ${data.names.length} shapes)`;
$('seek').max = String(frames - 1);

// The frame shown at time t: the last one at or before it.
function frameAt(t) {
  let lo = 0, hi = frames - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (data.times[mid] <= t + 1e-6) lo = mid; else hi = mid - 1;
  }
  return lo;
}

// --- The character.
const box = $('character');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
box.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2b2e33);
scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 2.0);
sun.position.set(0.3, 0.5, 1);
scene.add(sun);
const camera = new THREE.PerspectiveCamera(20, 1, 0.01, 100);
let mixer = null, face = null;

function resize() {
  const w = box.clientWidth, h = box.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = '100%';
  renderer.domElement.style.height = '100%';
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}

// fxr's characters are one mesh whose parts (skin, eyes, teeth, ...) are
// primitives sharing one vertex buffer and its 53 morph targets; three.js
// makes each a mesh with its own copy of the morph texture (19 x 26,719
// vertices x 53 targets: seconds before the first frame). One mesh with a
// group per part draws the same with one texture. Returns the morphing mesh
// (the largest one, when its parts do not share a buffer), and keeps the
// clip's morph track for it only.
function mergeParts(root, clip) {
  const parts = [];
  root.traverse((o) => { if (o.isMesh && o.morphTargetInfluences) parts.push(o); });
  if (!parts.length) return null;
  const first = parts[0], position = first.geometry.attributes.position;
  const shared = parts.every((p) => p.geometry.attributes.position === position && p.geometry.index &&
                                    p.parent === first.parent && p.morphTargetInfluences.length === first.morphTargetInfluences.length);
  let mesh = first;
  if (parts.length > 1 && shared) {
    const g = new THREE.BufferGeometry();
    for (const [name, attr] of Object.entries(first.geometry.attributes)) g.setAttribute(name, attr);
    g.morphAttributes = first.geometry.morphAttributes;
    g.morphTargetsRelative = first.geometry.morphTargetsRelative;
    const indices = [];
    parts.forEach((p, i) => {
      g.addGroup(indices.length, p.geometry.index.count, i);
      for (const v of p.geometry.index.array) indices.push(v);
    });
    g.setIndex(indices);
    mesh = new THREE.Mesh(g, parts.map((p) => p.material));
    mesh.morphTargetDictionary = first.morphTargetDictionary;
    mesh.morphTargetInfluences = first.morphTargetInfluences.slice();
    mesh.position.copy(first.position);
    mesh.quaternion.copy(first.quaternion);
    mesh.scale.copy(first.scale);
    first.parent.add(mesh);
    for (const p of parts) p.parent.remove(p);
  } else {
    for (const p of parts) if (p.geometry.attributes.position.count > mesh.geometry.attributes.position.count) mesh = p;
    return mesh;  // each part keeps its own track
  }
  if (parts.length === 1) return mesh;
  // The morph tracks name their mesh (by name, else uuid): the first part's
  // now drives the merged mesh, under a name no other node has; the other
  // parts' go with them.
  const target = (t) => t.name.slice(0, t.name.lastIndexOf('.'));
  const keep = first.name || first.uuid, gone = new Set(parts.slice(1).map((p) => p.name || p.uuid));
  mesh.name = 'fxr_face';
  for (const t of clip.tracks) if (target(t) === keep && t.name.endsWith('.morphTargetInfluences')) t.name = 'fxr_face.morphTargetInfluences';
  clip.tracks = clip.tracks.filter((t) => !gone.has(target(t)));
  return mesh;
}

async function loadCharacter() {
  // The browser's own base64 decoder (a data: URL), ~10x faster than atob in a loop.
  const bytes = await (await fetch(`data:model/gltf-binary;base64,${data.glb}`)).arrayBuffer();
  marks.decoded = performance.now();
  return new Promise((resolve, reject) => {
    new GLTFLoader().parse(bytes, '', (gltf) => {
      scene.add(gltf.scene);
      if (!gltf.animations.length) throw new Error('the glb has no animation (fxr retarget --glb writes one)');
      const clip = gltf.animations[0];
      face = mergeParts(gltf.scene, clip);
      if (!face) throw new Error('the glb has no mesh with morph targets');
      mixer = new THREE.AnimationMixer(gltf.scene);
      mixer.clipAction(clip).play();
      // Frame the head: the morphing mesh's box at rest (a box with the morph
      // targets' reach is larger), seen from the front.
      gltf.scene.updateMatrixWorld(true);
      const b = new THREE.Box3().setFromBufferAttribute(face.geometry.attributes.position).applyMatrix4(face.matrixWorld);
      const c = b.getCenter(new THREE.Vector3()), size = b.getSize(new THREE.Vector3());
      const d = 1.15 * Math.max(size.y, size.x) / (2 * Math.tan(THREE.MathUtils.degToRad(camera.fov / 2)));
      camera.position.set(c.x, c.y, b.max.z + d);
      camera.lookAt(c);
      resolve();
    }, reject);
  });
}

// --- The curves: the shapes that move most, and the cursor.
const std = data.names.map((_, k) => {
  let s = 0, s2 = 0;
  for (const w of data.weights) { s += w[k]; s2 += w[k] * w[k]; }
  return Math.sqrt(Math.max(0, s2 / frames - (s / frames) ** 2));
});
const shown = data.names.map((n, k) => k).sort((a, b) => std[b] - std[a]).slice(0, 8);
const colours = ['#e9a33b', '#4fb3d9', '#8bc34a', '#e57373', '#ba68c8', '#ffd54f', '#4db6ac', '#a1887f'];

function drawCurves(frame) {
  const cv = $('curves'), g = cv.getContext('2d');
  cv.width = cv.clientWidth;
  cv.height = cv.clientHeight;
  const W = cv.width - 200, H = cv.height - 20, t0 = data.times[0], t1 = data.times[frames - 1] || 1;
  const x = (t) => 10 + (W - 10) * (t - t0) / Math.max(1e-9, t1 - t0), y = (w) => 10 + (H - 10) * (1 - w);
  g.clearRect(0, 0, cv.width, cv.height);
  shown.forEach((k, j) => {
    g.strokeStyle = colours[j];
    g.beginPath();
    data.weights.forEach((w, i) => (i ? g.lineTo(x(data.times[i]), y(w[k])) : g.moveTo(x(data.times[i]), y(w[k]))));
    g.stroke();
    g.fillStyle = colours[j];
    g.fillText(`${data.names[k]} (std ${std[k].toFixed(2)})`, W + 10, 20 + 16 * j);
  });
  g.strokeStyle = '#fff';
  g.beginPath();
  g.moveTo(x(data.times[frame]), 5);
  g.lineTo(x(data.times[frame]), H + 12);
  g.stroke();
}

function drawActive(frame) {
  const w = data.weights[frame];
  const top = data.names.map((n, k) => k).sort((a, b) => w[b] - w[a]).slice(0, 10);
  $('active').innerHTML = top.map((k) =>
    `<div><span style="width:130px">${data.names[k]}</span><span class="bar" style="width:${Math.round(70 * w[k])}px"></span>${w[k].toFixed(2)}</div>`).join('');
}

function show(frame) {
  mixer.setTime(data.times[frame]);
  renderer.render(scene, camera);
  marks.rendered ??= performance.now();
  drawCurves(frame);
  drawActive(frame);
  $('seek').value = String(frame);
  $('clock').textContent = `frame ${data.frames[frame]}, ${data.times[frame].toFixed(2)} s${data.found[frame] ? '' : ' (no face)'}`;
}

// What the page shows, for a check from outside (headless Chromium).
function report(frame) {
  const weights = {};
  for (const [name, i] of Object.entries(face.morphTargetDictionary)) weights[name] = face.morphTargetInfluences[i];
  const canvas = renderer.domElement.getBoundingClientRect();
  const q = face.getWorldQuaternion(new THREE.Quaternion());
  $('state').textContent = JSON.stringify({ frame, row: data.frames[frame], time_s: data.times[frame], weights,
    head: [q.x, q.y, q.z, q.w],
    errors, load_ms: performance.now(), marks, canvas: [canvas.left, canvas.top, canvas.width, canvas.height] });
}

// The video drives the time; without a playable video the slider and play
// button step through the frames on their own.
const video = $('video');
let playing = false, clockStart = 0, timeStart = 0;
function tick() {
  if (!playing) return;
  const t = video.readyState >= 2 && !video.error ? video.currentTime
                                                   : timeStart + (performance.now() - clockStart) / 1000;
  const f = frameAt(t);
  show(f);
  if (f >= frames - 1) { playing = false; $('play').textContent = 'play'; return; }
  requestAnimationFrame(tick);
}
$('play').onclick = () => {
  playing = !playing;
  $('play').textContent = playing ? 'pause' : 'play';
  if (playing) {
    timeStart = data.times[+$('seek').value];
    clockStart = performance.now();
    if (data.video && !video.error) video.play().catch(() => {});
    requestAnimationFrame(tick);
  } else video.pause();
};
$('seek').oninput = () => {
  const f = +$('seek').value;
  if (data.video && !video.error) video.currentTime = data.times[f];
  show(f);
};
window.addEventListener('resize', () => { resize(); show(+$('seek').value); });

async function main() {
  resize();
  if (data.video) video.src = data.video;
  await loadCharacter();
  marks.character = performance.now();
  const frame = wanted ?? 0;
  if (data.video && wanted !== null) {
    // The video at the frame's time, when it can play it (a missing codec is not the page's error).
    await new Promise((resolve) => {
      video.addEventListener('seeked', resolve, { once: true });
      video.addEventListener('error', resolve, { once: true });
      video.addEventListener('loadedmetadata', () => { video.currentTime = data.times[frame] + 1e-3; }, { once: true });
      setTimeout(resolve, 3000);
    });
  }
  marks.video = performance.now();
  show(frame);
  report(frame);
}
main().catch((e) => { errors.push(String(e && e.stack || e)); $('state').textContent = JSON.stringify({ errors }); });
