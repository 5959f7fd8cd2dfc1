// fapplayer's viewer: a .glb from `fapplayer export` played in three.js with the offline renderer's look.
//
// - The file's skeleton is animated by three's AnimationMixer, sampled at the clock's time: the
//   audio's currentTime when there is audio, else a wall clock. Its STEP keys put frame k at
//   k / fps, so the frame shown is always the audio's.
// - Morph targets are applied here, in JavaScript, on the sparse rows each target moves, and
//   normals are recomputed on the part's own (unsplit) topology: on software WebGL this is
//   faster than three's shader morphing over a hundred targets, and seams do not show.
// - The lighting is fapplayer's three-point rig ported to a vertex shader (render/lighting.py:
//   wrapped Lambert diffuse, sky/ground ambient, Blinn-Phong with Schlick's rational power,
//   gamma 2.2 per vertex, the texture multiplying the encoded colour), its constants read from
//   the file's extras, the lights turning with the camera as the offline renderer sets them.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const config = JSON.parse(document.getElementById('fapplayer-config').textContent);
const params = new URLSearchParams(location.search);
const fixedSize = params.get('size') ? params.get('size').split('x').map(Number) : null;

THREE.ColorManagement.enabled = false; // colours go to the screen as computed, like pyrender's FLAT pass

const stage = document.getElementById('stage');
const note = document.getElementById('note');
const timeline = document.getElementById('timeline');
const clock = document.getElementById('clock');
const playButton = document.getElementById('play');

// Multisampling costs 1.8 to 2.3 times the frame on a software rasteriser (benchmarks/bench_web.py)
// for smoother edges only: on where WebGL runs on a GPU, off on SwiftShader or llvmpipe; ?aa=0|1 decides.
function softwareWebGL() {
  const gl = document.createElement('canvas').getContext('webgl2');
  if (!gl) return false;
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const name = String(info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER));
  const lose = gl.getExtension('WEBGL_lose_context');
  if (lose) lose.loseContext();
  return /swiftshader|llvmpipe|softpipe|software/i.test(name);
}
const antialias = params.has('aa') ? params.get('aa') !== '0' : !softwareWebGL();
const renderer = new THREE.WebGLRenderer({ antialias, preserveDrawingBuffer: true });
renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
renderer.setPixelRatio(fixedSize ? 1 : window.devicePixelRatio);
stage.appendChild(renderer.domElement);
if (fixedSize) document.body.classList.add('fixed');

const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(25, 4 / 3, 0.01, 100);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;

const audio = new Audio();
audio.preload = 'auto';
let audioOffset = 0;
let hasAudio = false;

const VERTEX = /* glsl */`
#include <common>
#include <morphtarget_pars_vertex>
#include <skinning_pars_vertex>
uniform vec3 lightDirections[3];
uniform float lightIntensities[3];
uniform float ambientSky;
uniform float ambientGround;
uniform float wrap;
uniform float specular;
uniform float shininess;
uniform float gamma;
uniform vec3 albedo;
varying vec3 vColor;
varying vec2 vUv;
void main() {
  #include <morphinstance_vertex>
  #include <beginnormal_vertex>
  #include <morphnormal_vertex>
  #include <skinbase_vertex>
  #include <skinnormal_vertex>
  #include <begin_vertex>
  #include <morphtarget_vertex>
  #include <skinning_vertex>
  vec4 world = modelMatrix * vec4(transformed, 1.0);
  vec3 n = normalize(mat3(modelMatrix) * objectNormal);
  vec3 toCamera = normalize(cameraPosition - world.xyz);
  // Surfaces drawn two-sided are lit from the side the camera sees.
  float side = dot(n, toCamera) >= 0.0 ? 1.0 : -1.0;
  n *= side;
  float light = ambientGround + (ambientSky - ambientGround) * (0.5 + 0.5 * n.y);
  float highlight = 0.0;
  for (int j = 0; j < 3; j++) {
    vec3 l = lightDirections[j];
    float d = (dot(n, l) + wrap) / (1.0 + wrap);
    light += d > 0.0 ? lightIntensities[j] * d * d : 0.0;
    float ndl = dot(n, l);
    vec3 h = l + toCamera;
    float hl = length(h) + 1e-30;
    float a = dot(n, h);
    float term = lightIntensities[j] * specular * a / (shininess * hl - shininess * a + a);
    highlight += (ndl > 0.0 && a > 0.0) ? term : 0.0;
  }
  vColor = pow(clamp(light * albedo + highlight, 0.0, 1.0), vec3(1.0 / gamma));
#ifdef USE_MAP
  vUv = uv;
#endif
  gl_Position = projectionMatrix * viewMatrix * world;
}`;

const FRAGMENT = /* glsl */`
uniform float alpha;
#ifdef USE_MAP
uniform sampler2D map;
#endif
varying vec3 vColor;
varying vec2 vUv;
void main() {
  vec4 colour = vec4(vColor, alpha);
#ifdef USE_MAP
  colour *= texture2D(map, vUv);
#endif
  gl_FragColor = clamp(colour, 0.0, 1.0);
}`;

// ------------------------------------------------------------------------------------- the face
class Face {
  constructor(gltf) {
    this.gltf = gltf;
    this.extras = (gltf.parser.json.extras || {}).fapplayer || {};
    this.root = gltf.scene;
    this.look = this.extras.look;
    this.stream = this.extras.stream || null;
    this.metresPerUnit = this.extras.metres_per_unit || 1;
    this.parts = [];
    this.uniforms = [];
    this.root.traverse((object) => {
      if (object.isMesh) this.parts.push(this.preparePart(object));
    });
    this.cameras = {};
    for (const cam of gltf.cameras || []) {
      cam.updateWorldMatrix(true, false);
      this.cameras[cam.name.replace(/^camera[ _]/, '')] = cam;
    }
    this.clip = gltf.animations[0] || null;
    this.mixer = new THREE.AnimationMixer(this.root);
    if (this.clip) {
      this.action = this.mixer.clipAction(this.clip);
      this.action.setLoop(THREE.LoopOnce, 1);
      this.action.clampWhenFinished = true;
      this.action.play();
      this.keys = this.clip.tracks[0].times; // every track shares the stream's key times
    }
    this.mixer.setTime(0);
    // ?morph=shader leaves morphing to three's shader (benchmarks/bench_web.py compares the two).
    this.cpuMorph = params.get('morph') !== 'shader';
    if (this.cpuMorph) for (const part of this.parts) part.stripMorphs();
    this.shownTime = null;
  }

  get duration() { return this.stream ? this.stream.duration : 0; }

  preparePart(mesh) {
    const source = mesh.material;
    const finish = source.userData || {};
    const uniforms = {
      lightDirections: { value: [new THREE.Vector3(), new THREE.Vector3(), new THREE.Vector3()] },
      lightIntensities: { value: this.look.lights.map((l) => l.intensity) },
      ambientSky: { value: this.look.ambient_sky },
      ambientGround: { value: this.look.ambient_ground },
      wrap: { value: this.look.wrap },
      gamma: { value: this.look.gamma },
      specular: { value: finish.specular ?? 0.05 },
      shininess: { value: finish.shininess ?? 12 },
      albedo: { value: new THREE.Vector3(1, 1, 1) },
      alpha: { value: source.opacity },
    };
    const defines = {};
    if (source.map) {
      // The texture multiplies the encoded colour as it is stored (pyrender's FLAT pass does not
      // decode it), filtered linearly without mipmaps as the offline renderer does.
      source.map.colorSpace = THREE.NoColorSpace;
      source.map.generateMipmaps = false;
      source.map.minFilter = THREE.LinearFilter;
      source.map.needsUpdate = true;
      uniforms.map = { value: source.map };
      defines.USE_MAP = '';
    } else {
      uniforms.albedo.value.set(source.color.r, source.color.g, source.color.b);
    }
    const material = new THREE.ShaderMaterial({
      uniforms, defines, vertexShader: VERTEX, fragmentShader: FRAGMENT,
      // Blended parts write depth as pyrender draws them (GLTFLoader turns depth writes off for
      // BLEND); their triangles are ordered far to near (Part.sortTriangles), as the renderer's are.
      side: source.side, transparent: source.transparent, depthWrite: true,
    });
    this.uniforms.push(uniforms);
    mesh.material = material;
    mesh.frustumCulled = false;
    return new Part(mesh);
  }

  // Lights fixed to the camera, as play's three_point_lights(camera pose) sets them.
  aimLights(camera) {
    const rotation = new THREE.Matrix3().setFromMatrix4(camera.matrixWorld);
    const directions = this.look.lights.map((l) => new THREE.Vector3(...l.direction).applyMatrix3(rotation).normalize());
    for (const u of this.uniforms) u.lightDirections.value.forEach((v, j) => v.copy(directions[j]));
  }

  frameAt(t) {
    if (!this.keys) return 0;
    let lo = 0, hi = this.keys.length - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (this.keys[mid] <= t) lo = mid; else hi = mid - 1; }
    return Math.min(lo, this.stream.frames - 1);
  }

  show(t) {
    if (this.shownTime === t) return false;
    if (this.action) {
      // A LoopOnce action that reached its end pauses itself; seeking back must move it again.
      this.action.paused = false;
      this.action.enabled = true;
    }
    this.mixer.setTime(Math.max(0, t));
    if (this.cpuMorph) for (const part of this.parts) part.morph();
    this.shownTime = t;
    return true;
  }

  vertices(name) {
    const part = this.parts.find((p) => p.mesh.name === name);
    if (!part) throw new Error(`no part ${name}`);
    return part.worldVertices(1 / this.metresPerUnit);
  }
}

class Part {
  constructor(mesh) {
    this.mesh = mesh;
    const geometry = mesh.geometry;
    this.position = geometry.attributes.position;
    this.normal = geometry.attributes.normal;
    this.base = Float32Array.from(this.position.array);
    this.index = geometry.index ? geometry.index.array : null;
    const seams = (mesh.userData || {}).seam_vertices || []; // the mesh's extras
    this.count = this.position.count;
    this.own = this.count - seams.length; // the part's own vertices come first
    this.seams = Int32Array.from(seams);
    this.targets = [];
    for (const attribute of geometry.morphAttributes.position || []) {
      const a = attribute.array, rows = [], deltas = [];
      for (let i = 0; i < attribute.count; i++) {
        const x = a[3 * i], y = a[3 * i + 1], z = a[3 * i + 2];
        if (x !== 0 || y !== 0 || z !== 0) { rows.push(i); deltas.push(x, y, z); }
      }
      this.targets.push({ rows: Int32Array.from(rows), deltas: Float32Array.from(deltas) });
    }
    this.weights = new Float32Array(this.targets.length);
    this.faceNormals = this.index ? new Float32Array(this.index.length) : null;
  }

  stripMorphs() {
    // three would morph in the shader as well: its morph attributes go, the influences stay for the mixer.
    const geometry = this.mesh.geometry;
    geometry.morphAttributes = {};
    geometry.morphTargetsRelative = false;
  }

  morph() {
    const w = this.mesh.morphTargetInfluences;
    if (!w || !this.targets.length) return;
    let same = true;
    for (let k = 0; k < this.weights.length; k++) if (this.weights[k] !== w[k]) { same = false; break; }
    if (same) return;
    const p = this.position.array;
    p.set(this.base);
    for (let k = 0; k < this.targets.length; k++) {
      const weight = w[k];
      this.weights[k] = weight;
      if (weight === 0) continue;
      const { rows, deltas } = this.targets[k];
      for (let j = 0; j < rows.length; j++) {
        const i = 3 * rows[j], d = 3 * j;
        p[i] += weight * deltas[d];
        p[i + 1] += weight * deltas[d + 1];
        p[i + 2] += weight * deltas[d + 2];
      }
    }
    this.position.needsUpdate = true;
    this.updateNormals();
  }

  // Area-weighted vertex normals of the unsplit part (as render/kernels.vertex_normals): a seam's
  // copies add up on the part vertex they copy, so the two sides of a uv seam share one normal.
  updateNormals() {
    if (!this.index || !this.normal) return;
    const p = this.position.array, n = this.normal.array, f = this.index;
    n.fill(0);
    for (let t = 0; t < f.length; t += 3) {
      const a = 3 * f[t], b = 3 * f[t + 1], c = 3 * f[t + 2];
      const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
      const vx = p[c] - p[a], vy = p[c + 1] - p[a + 1], vz = p[c + 2] - p[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      n[a] += nx; n[a + 1] += ny; n[a + 2] += nz;
      n[b] += nx; n[b + 1] += ny; n[b + 2] += nz;
      n[c] += nx; n[c + 1] += ny; n[c + 2] += nz;
    }
    const own = this.own, seams = this.seams;
    for (let s = 0; s < seams.length; s++) {
      const i = 3 * (own + s), o = 3 * seams[s];
      n[o] += n[i]; n[o + 1] += n[i + 1]; n[o + 2] += n[i + 2];
    }
    for (let s = 0; s < seams.length; s++) {
      const i = 3 * (own + s), o = 3 * seams[s];
      n[i] = n[o]; n[i + 1] = n[o + 1]; n[i + 2] = n[o + 2];
    }
    for (let i = 0; i < n.length; i += 3) {
      const l = Math.hypot(n[i], n[i + 1], n[i + 2]);
      if (l < 1e-30) { n[i] = 0; n[i + 1] = 0; n[i + 2] = 1; } else { n[i] /= l; n[i + 1] /= l; n[i + 2] /= l; }
    }
    this.normal.needsUpdate = true;
  }

  worldVertices(scale) {
    const mesh = this.mesh, v = new THREE.Vector3(), out = new Array(3 * this.own);
    mesh.updateMatrixWorld(true);
    if (mesh.isSkinnedMesh) mesh.skeleton.update();
    for (let i = 0; i < this.own; i++) {
      v.fromBufferAttribute(this.position, i);
      if (mesh.isSkinnedMesh) mesh.applyBoneTransform(i, v);
      v.applyMatrix4(mesh.matrixWorld);
      out[3 * i] = v.x * scale; out[3 * i + 1] = v.y * scale; out[3 * i + 2] = v.z * scale;
    }
    return out;
  }

  // Blended triangles far to near from the camera, as the offline renderer orders them.
  // `unitsPerMetre` takes the camera into the mesh's own units (the skeleton scales them to metres).
  sortTriangles(cameraPosition, unitsPerMetre) {
    if (!this.mesh.material.transparent || !this.index) return;
    const f = this.index, p = this.position.array, count = f.length / 3;
    const local = this.mesh.worldToLocal(cameraPosition.clone()).multiplyScalar(unitsPerMetre);
    const order = new Array(count), distance = new Float32Array(count);
    for (let t = 0; t < count; t++) {
      let x = 0, y = 0, z = 0;
      for (let c = 0; c < 3; c++) { const i = 3 * f[3 * t + c]; x += p[i]; y += p[i + 1]; z += p[i + 2]; }
      distance[t] = Math.hypot(x / 3 - local.x, y / 3 - local.y, z / 3 - local.z);
      order[t] = t;
    }
    order.sort((a, b) => distance[b] - distance[a]);
    const copy = f.slice();
    order.forEach((t, k) => { f[3 * k] = copy[3 * t]; f[3 * k + 1] = copy[3 * t + 1]; f[3 * k + 2] = copy[3 * t + 2]; });
    this.mesh.geometry.index.needsUpdate = true;
  }
}

// ---------------------------------------------------------------------------------- the player
let face = null;
let playing = false;
let wallStart = 0, wallFrom = 0;
const stats = { frames: 0, since: performance.now(), fps: 0, drawn: 0, posed: 0, poseMs: 0 };
const state = { time: 0, frame: 0, audioTime: null };

// The clock: the audio's currentTime while the sound covers the time, else a wall clock (a
// stream longer than its sound goes on in silence, as `fapplayer play` fills it).
let clockIsAudio = false;

function audioCovers(t) {
  const at = t + audioOffset;
  return hasAudio && Number.isFinite(audio.duration) && at >= 0 && at < audio.duration;
}

function now() {
  if (!face) return 0;
  if (clockIsAudio) {
    if (!audio.ended) return audio.currentTime - audioOffset;
    clockIsAudio = false; // the sound ran out: the wall clock goes on from its end
    wallFrom = audio.duration - audioOffset;
    wallStart = performance.now();
  }
  return playing ? wallFrom + (performance.now() - wallStart) / 1000 : wallFrom;
}

function setTime(t) {
  t = Math.max(0, Math.min(t, face ? face.duration : 0));
  clockIsAudio = audioCovers(t);
  if (clockIsAudio) audio.currentTime = t + audioOffset;
  else if (hasAudio) audio.pause();
  wallFrom = t; wallStart = performance.now();
}

function play() {
  if (!face || !face.clip) return Promise.resolve();
  if (now() >= face.duration - 1e-6) setTime(0);
  playing = true;
  playButton.textContent = 'pause';
  wallStart = performance.now();
  return clockIsAudio ? audio.play() : Promise.resolve();
}

function pause() {
  wallFrom = now();
  wallStart = performance.now();
  playing = false;
  playButton.textContent = 'play';
  if (hasAudio) audio.pause();
}

function setView(name) {
  const cam = face && face.cameras[name];
  if (!cam) return;
  camera.position.setFromMatrixPosition(cam.matrixWorld);
  camera.quaternion.setFromRotationMatrix(cam.matrixWorld);
  camera.fov = cam.fov;
  camera.near = cam.near; camera.far = cam.far;
  // Orbit about the point on the view axis nearest the head's centre.
  const box = new THREE.Box3().setFromObject(face.root);
  const centre = box.getCenter(new THREE.Vector3());
  const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(camera.quaternion);
  const along = centre.clone().sub(camera.position).dot(forward);
  controls.target.copy(camera.position).addScaledVector(forward, along);
  camera.updateProjectionMatrix();
  camera.updateMatrixWorld(true);
  sortBlended();
}

function sortBlended() {
  if (face) for (const part of face.parts) part.sortTriangles(camera.position, 1 / face.metresPerUnit);
}

function resize() {
  const [w, h] = fixedSize || [stage.clientWidth, stage.clientHeight];
  renderer.setSize(w, h, !fixedSize);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}

function showNote(text, isError = false) {
  note.innerHTML = '';
  const span = document.createElement('span');
  if (isError) span.className = 'error';
  span.textContent = text;
  note.appendChild(span);
}

function describe() {
  if (!face) return;
  const s = face.stream;
  const what = s ? `${s.source || s.name}: ${s.frames} frames at ${s.fps} fps` : 'the face at rest (drop a .fap stream)';
  showNote(`${face.extras.face || 'face'} - ${what}` + (config.drop ? '' : ' - self-contained file: dropping a .fap needs `fapplayer view`'));
}

async function loadScene(buffer) {
  const loader = new GLTFLoader();
  const gltf = await loader.parseAsync(buffer, '');
  const next = new Face(gltf);
  if (face) scene.remove(face.root);
  const keepView = face !== null;
  face = next;
  scene.add(face.root);
  scene.background = new THREE.Color(...face.look.background);
  timeline.max = String(face.duration);
  timeline.step = face.stream ? String(1 / face.stream.fps) : 'any';
  playButton.disabled = !face.clip;
  playing = false;
  playButton.textContent = 'play';
  setTime(0);
  if (!keepView) setView(params.get('view') || 'front');
  face.show(0);
  sortBlended();
  describe();
}

async function loadStream(bytes, name) {
  if (!config.drop) throw new Error('this page was written by `fapplayer view --html`: reading a .fap needs the server of `fapplayer view`');
  const response = await fetch(`stream?name=${encodeURIComponent(name)}`, { method: 'POST', body: bytes });
  if (!response.ok) throw new Error(await response.text());
  pause();
  await loadScene(await response.arrayBuffer());
}

async function setAudio(url, offset = 0) {
  if (!/^(data|blob):/.test(url)) {
    // Held whole in the page, so that seeking never depends on the server answering ranges.
    const response = await fetch(url);
    if (!response.ok) throw new Error(await response.text());
    url = URL.createObjectURL(await response.blob());
  }
  audio.src = url;
  audioOffset = offset;
  hasAudio = true;
  return new Promise((resolve, reject) => {
    audio.addEventListener('loadedmetadata', () => resolve(), { once: true });
    audio.addEventListener('error', () => reject(new Error('the audio could not be read')), { once: true });
  });
}

function tick() {
  requestAnimationFrame(tick);
  if (!face) return;
  let t = now();
  if (playing && t >= face.duration) { pause(); setTime(face.duration); t = face.duration; }
  const audioTime = clockIsAudio ? audio.currentTime : null;
  const t0 = performance.now();
  if (face.show(t)) { stats.posed++; stats.poseMs += performance.now() - t0; }
  face.aimLights(camera);
  renderer.render(scene, camera);
  stats.drawn++;
  state.time = t; state.frame = face.frameAt(t); state.audioTime = audioTime;
  stats.frames++;
  const wall = performance.now();
  if (wall - stats.since >= 1000) { stats.fps = (1000 * stats.frames) / (wall - stats.since); stats.frames = 0; stats.since = wall; }
  if (document.activeElement !== timeline) timeline.value = String(t);
  const k = face.stream ? `frame ${state.frame + 1} / ${face.stream.frames}` : 'no stream';
  clock.textContent = `${t.toFixed(2)} s  ${k}`;
}

// ------------------------------------------------------------------------------------- controls
playButton.addEventListener('click', () => (playing ? pause() : play()));
timeline.addEventListener('input', () => setTime(Number(timeline.value)));
document.querySelectorAll('[data-view]').forEach((b) => b.addEventListener('click', () => setView(b.dataset.view)));
controls.addEventListener('end', sortBlended);
window.addEventListener('resize', resize);
window.addEventListener('keydown', (e) => { if (e.code === 'Space' && e.target === document.body) { e.preventDefault(); playing ? pause() : play(); } });

async function dropped(file) {
  const lower = file.name.toLowerCase();
  try {
    if (lower.endsWith('.fap')) {
      showNote(`reading ${file.name}...`);
      await loadStream(await file.arrayBuffer(), file.name);
    } else if (file.type.startsWith('audio/') || /\.(wav|mp3|ogg|flac|m4a)$/.test(lower)) {
      await setAudio(URL.createObjectURL(file));
      setTime(0);
      showNote(`sound: ${file.name}`);
    } else {
      showNote(`error: ${file.name}: expected a .fap stream or a sound file`, true);
    }
  } catch (err) {
    showNote(String(err.message || err).trim(), true);
  }
}

window.addEventListener('dragover', (e) => { e.preventDefault(); document.body.classList.add('dragging'); });
window.addEventListener('dragleave', () => document.body.classList.remove('dragging'));
window.addEventListener('drop', (e) => {
  e.preventDefault();
  document.body.classList.remove('dragging');
  for (const file of e.dataTransfer.files) dropped(file);
});

// ------------------------------------------------------------------------------------- start
async function start() {
  resize();
  let buffer;
  if (config.sceneData) {
    buffer = Uint8Array.from(atob(config.sceneData), (c) => c.charCodeAt(0)).buffer;
  } else {
    const response = await fetch(config.scene);
    if (!response.ok) throw new Error(await response.text());
    buffer = await response.arrayBuffer();
  }
  await loadScene(buffer);
  const offset = face.extras.audio ? face.extras.audio.offset || 0 : 0;
  if (config.audio) await setAudio(config.audio, offset);
  setTime(Number(params.get('t') || 0));
  requestAnimationFrame(tick);
}

// What tests and benchmarks (and the curious, from the console) can ask the page.
window.fapplayer = {
  antialias,
  ready: start().then(() => true, (err) => { showNote(String(err.message || err), true); throw err; }),
  state, stats,
  play, pause, setTime,
  setView,
  loadStream, dropped,
  vertices: (name) => face.vertices(name),
  frameAt: (t) => face.frameAt(t),
  // Show time t now (the clock moves there too, paused), drawn before this returns.
  show: (t) => { pause(); setTime(t); face.show(t); face.aimLights(camera); renderer.render(scene, camera); return face.frameAt(t); },
  // Draws per second over `seconds` (benchmarks/bench_web.py), and the mean time of posing a frame.
  measure: (seconds) => {
    const drawn = stats.drawn, posed = stats.posed, poseMs = stats.poseMs, start = performance.now();
    return new Promise((resolve) => setTimeout(() => resolve({
      fps: (1000 * (stats.drawn - drawn)) / (performance.now() - start),
      poseMs: stats.posed > posed ? (stats.poseMs - poseMs) / (stats.posed - posed) : 0,
      posed: stats.posed - posed,
    }), 1000 * seconds));
  },
  weights: (name) => Array.from(face.parts.find((p) => p.mesh.name === name).mesh.morphTargetInfluences || []),
  get face() { return face; },
  get audio() { return audio; },
};
