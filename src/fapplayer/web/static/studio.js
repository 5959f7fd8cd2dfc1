// fapplayer's personalisation page (`fapplayer fit --interactive`): the photos with their feature
// points, draggable, and the fitted head in three views, textured from the photos.
//
// - A point moves where it is dragged; the head follows at once, here: each fit the server sends
//   carries, for every measured point, its DFFD influence (the Sibson coordinates of every vertex
//   for that point's control) and how a drag on each photo moves it in 3-D (web/preview.py), so
//   the page adds influence x move to the fitted vertices while the point moves. On release the
//   points go to the server, which fits them again (identity and DFFD, fit/photos.py), and the
//   page takes that fit when it comes: the approximation never stands for long.
// - The skin is textured by projecting the photos onto it, an approximation of
//   fit.texture.photo_texture's blend (front n_z^2, side the rest, each photo's face mask, the
//   head's own albedo in the photos' colour where neither sees it; no shading removal, no test of
//   which photo sees which vertex). Save writes the head textured by photo_texture itself.
// - Each photo shows, besides its points, where the fitted head's point falls (a pink cross, a
//   dashed line to the point when they differ): what the fit could not reach. With "head's
//   points" on, the points no photo measured show where the fit put them; dragging one onto the
//   photo measures it there.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const config = JSON.parse(document.getElementById('fapplayer-config').textContent);
const params = new URLSearchParams(location.search);
const fixedSize = params.get('size') ? params.get('size').split('x').map(Number) : null;
THREE.ColorManagement.enabled = false; // photo colours go to the screen as they are, as the offline renderer's FLAT pass

const statusLine = document.getElementById('status');
const hoverLine = document.getElementById('hover');
const warningLine = document.getElementById('warnings');
const saveButton = document.getElementById('save');
const undoButton = document.getElementById('undo');

// ------------------------------------------------------------------------------- wire format
const TYPED = { float32: Float32Array, int32: Int32Array, uint32: Uint32Array, uint8: Uint8Array };

// preview.py's pack: "FAPP", uint32 header length, JSON header, 4-byte aligned arrays.
function unpack(buffer) {
  const bytes = new Uint8Array(buffer);
  if (String.fromCharCode(...bytes.subarray(0, 4)) !== 'FAPP') throw new Error('not a fapplayer preview');
  const n = new DataView(buffer).getUint32(4, true);
  const header = JSON.parse(new TextDecoder().decode(bytes.subarray(8, 8 + n)));
  const arrays = {};
  for (const [name, a] of Object.entries(header.arrays)) {
    const count = a.shape.reduce((x, y) => x * y, 1);
    arrays[name] = new TYPED[a.dtype](buffer, 8 + n + a.offset, count);
  }
  return { header, arrays };
}

async function fetchOk(url, options) {
  const response = await fetch(url, options);
  if (!response.ok) throw new Error((await response.text()).trim());
  return response;
}

// ------------------------------------------------------------------------------------- state
const state = {
  session: null,
  views: [],
  points: {}, // view -> id -> [u, v]: what the user sees and what Save writes
  history: [], // earlier `points`, for undo
  selected: null, // { view, id }
  fit: null, // the fit shown: { header, arrays }
  posted: 0, // fits asked for and not answered
  savedKey: null,
  saving: false,
  error: null,
};
const copyPoints = (p) => JSON.parse(JSON.stringify(p));
const pointsKey = (p) => JSON.stringify(Object.fromEntries(Object.entries(p).map(([v, pts]) => [v,
  Object.fromEntries(Object.keys(pts).sort().map((k) => [k, pts[k].map((c) => Math.round(c * 100) / 100)]))])));

function remember() {
  state.history.push(copyPoints(state.points));
  if (state.history.length > 200) state.history.shift();
  undoButton.disabled = false;
}

function setStatus(text, kind = '') {
  statusLine.textContent = text;
  statusLine.className = kind;
}

function describeFit() {
  if (state.error) { setStatus(state.error, 'error'); return; }
  if (state.saving) { setStatus('saving: fitting, texturing and writing...', 'busy'); return; }
  if (state.posted > 0) { setStatus('fitting...', 'busy'); return; }
  const fit = state.fit;
  if (!fit) { setStatus('fitting the head to the points...', 'busy'); return; }
  const h = fit.header;
  const measured = Object.keys(h.measured).length;
  const unsaved = pointsKey(state.points) !== state.savedKey;
  const prior = h.from_prior.length ? `, ${h.from_prior.length} from the identity prior` : '';
  setStatus(`fitted ${measured} points in ${h.seconds.toFixed(1)} s${prior}`
    + (unsaved ? ' - not saved' : ' - saved'));
  warningLine.textContent = h.warnings.length ? `warning: ${h.warnings.join(' | ')}` : '';
  warningLine.title = h.warnings.join('\n');
}

// ----------------------------------------------------------------------------- photo panels
const SVG = 'http://www.w3.org/2000/svg';
function svg(tag, attributes = {}, parent = null) {
  const element = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attributes)) element.setAttribute(k, v);
  if (parent) parent.appendChild(element);
  return element;
}

class PhotoPanel {
  constructor(view, photo, container) {
    this.view = view;
    this.photo = photo;
    this.element = document.createElement('div');
    this.element.className = 'panel';
    this.element.dataset.view = view;
    container.appendChild(this.element);
    this.svg = svg('svg', { 'aria-label': `${view} photo` }, this.element);
    this.image = svg('image', { href: photo.image, x: 0, y: 0, width: photo.width, height: photo.height,
      preserveAspectRatio: 'none' }, this.svg);
    this.misses = svg('g', {}, this.svg);
    this.priors = svg('g', {}, this.svg);
    this.ghosts = svg('g', {}, this.svg);
    this.layer = svg('g', {}, this.svg);
    this.caption = document.createElement('div');
    this.caption.className = 'caption';
    this.element.appendChild(this.caption);
    this.markers = new Map();
    this.box = null;
    this.drag = null;
    this.svg.addEventListener('pointerdown', (e) => this.down(e));
    this.svg.addEventListener('pointermove', (e) => this.move(e));
    this.svg.addEventListener('pointerup', (e) => this.up(e));
    this.svg.addEventListener('pointercancel', (e) => this.up(e));
    this.svg.addEventListener('wheel', (e) => this.wheel(e), { passive: false });
    this.svg.addEventListener('dblclick', (e) => { if (!e.target.closest('.pt, .prior')) this.home(!this.whole); });
  }

  get points() { return state.points[this.view]; }

  // The face: its points with a margin (their spread each way), in the panel's shape; `whole` the photo.
  home(whole = false) {
    const r = this.element.getBoundingClientRect();
    const aspect = Math.max(r.width, 1) / Math.max(r.height, 1);
    let [x0, y0, x1, y1] = [0, 0, this.photo.width, this.photo.height];
    const uv = Object.values(this.points);
    if (!whole && uv.length >= 2) {
      const us = uv.map((p) => p[0]), vs = uv.map((p) => p[1]);
      const spread = Math.max(Math.max(...us) - Math.min(...us), Math.max(...vs) - Math.min(...vs));
      [x0, y0, x1, y1] = [Math.min(...us) - 0.45 * spread, Math.min(...vs) - 0.6 * spread,
        Math.max(...us) + 0.45 * spread, Math.max(...vs) + 0.35 * spread];
    }
    let w = x1 - x0, h = y1 - y0;
    if (w / h < aspect) w = h * aspect; else h = w / aspect;
    this.box = { x: (x0 + x1 - w) / 2, y: (y0 + y1 - h) / 2, w, h };
    this.whole = whole;
    this.layout();
  }

  // photo pixels per screen pixel, which keeps markers one size however far one zooms
  scale() {
    const r = this.svg.getBoundingClientRect();
    return Math.max(this.box.w / Math.max(r.width, 1), this.box.h / Math.max(r.height, 1));
  }

  layout() {
    this.svg.setAttribute('viewBox', `${this.box.x} ${this.box.y} ${this.box.w} ${this.box.h}`);
    this.draw();
  }

  toPhoto(event) {
    const p = new DOMPoint(event.clientX, event.clientY).matrixTransform(this.svg.getScreenCTM().inverse());
    return [p.x, p.y];
  }

  toClient(u, v) {
    const p = new DOMPoint(u, v).matrixTransform(this.svg.getScreenCTM());
    return { x: p.x, y: p.y };
  }

  marker(id, layer, kind) {
    const g = svg('g', { class: kind, 'data-id': id }, layer);
    svg('circle', { r: kind === 'pt' ? 4.5 : 4 }, g);
    const label = svg('text', { x: 6, y: -5 }, g);
    label.textContent = id;
    return g;
  }

  // Markers for the points of this photo; the head's other points; where the head's points land.
  draw() {
    if (!this.box) return;
    const k = this.scale();
    const points = this.points;
    const confidence = this.photo.confidence || {};
    const start = state.session.points[this.view] || {};
    for (const [id, g] of this.markers) if (!(id in points)) { g.remove(); this.markers.delete(id); }
    // A name shows where it has room (zoom in to read crowded ones; a hovered or selected point always shows its name).
    const entries = Object.entries(points);
    const room = 18 * k;
    for (const [id, [u, v]] of entries) {
      let g = this.markers.get(id);
      if (!g) { g = this.marker(id, this.layer, 'pt'); this.markers.set(id, g); }
      g.setAttribute('transform', `translate(${u} ${v}) scale(${k})`);
      const was = start[id];
      g.classList.toggle('changed', !was || Math.hypot(was[0] - u, was[1] - v) > 0.005);
      g.classList.toggle('low', ['C', 'rough'].includes(confidence[id]));
      g.classList.toggle('selected', !!state.selected && state.selected.view === this.view && state.selected.id === id);
      g.classList.toggle('crowded', entries.some(([other, [ou, ov]]) => other !== id
        && Math.abs(ou - u) < room && Math.abs(ov - v) < 0.6 * room));
    }
    this.drawHead(k);
    this.caption.textContent = `${this.view}: ${this.photo.name}, ${Object.keys(points).length} points`
      + (this.photo.score < 1 ? ` (face score ${this.photo.score.toFixed(2)})` : '');
  }

  drawHead(k) {
    this.ghosts.replaceChildren();
    this.misses.replaceChildren();
    this.priors.replaceChildren();
    if (!preview.ready) return;
    const points = this.points;
    const priors = [];
    const cross = `M-4,0H4M0,-4V4`;
    for (const id of preview.pointIds) {
      const landed = preview.landed(this.view, id);
      if (!landed) continue;
      const [gu, gv] = landed;
      if (id in points) {
        const [u, v] = points[id];
        if (Math.hypot(u - gu, v - gv) > 1.5 * k) {
          svg('line', { class: 'miss', x1: u, y1: v, x2: gu, y2: gv, 'vector-effect': 'non-scaling-stroke' }, this.misses);
          const g = svg('g', { class: 'ghost', transform: `translate(${gu} ${gv}) scale(${k})` }, this.ghosts);
          svg('path', { d: cross }, g);
        }
      } else if (preview.visibleOn(this.view, id)) {
        const g = this.marker(id, this.priors, 'prior');
        g.setAttribute('transform', `translate(${gu} ${gv}) scale(${k})`);
        priors.push([g, gu, gv]);
      }
    }
    const room = 18 * k, all = [...priors.map(([, u, v]) => [u, v]), ...Object.values(points)];
    for (const [g, u, v] of priors) {
      const near = all.filter(([ou, ov]) => Math.abs(ou - u) < room && Math.abs(ov - v) < 0.6 * room).length;
      g.classList.toggle('crowded', near > 1);
    }
  }

  down(event) {
    if (event.button !== 0) return;
    const target = event.target.closest('.pt, .prior');
    this.svg.setPointerCapture(event.pointerId);
    if (target) {
      const id = target.dataset.id;
      const before = copyPoints(state.points);
      if (target.classList.contains('prior')) {
        const landed = preview.landed(this.view, id);
        this.points[id] = [landed[0], landed[1]];
      }
      const [u, v] = this.toPhoto(event);
      const [pu, pv] = this.points[id];
      this.drag = { kind: 'point', id, before, offset: [pu - u, pv - v], moved: target.classList.contains('prior') };
      select(this.view, id);
    } else {
      this.drag = { kind: 'pan', from: [event.clientX, event.clientY], box: { ...this.box } };
      this.svg.style.cursor = 'grabbing';
    }
    event.preventDefault();
  }

  move(event) {
    const drag = this.drag;
    if (!drag) {
      const target = event.target.closest('.pt, .prior');
      if (target) showHover(this.view, target.dataset.id);
      return;
    }
    if (drag.kind === 'pan') {
      const k = this.scale();
      this.box.x = drag.box.x - (event.clientX - drag.from[0]) * k;
      this.box.y = drag.box.y - (event.clientY - drag.from[1]) * k;
      this.layout();
      return;
    }
    const [u, v] = this.toPhoto(event);
    this.points[drag.id] = [u + drag.offset[0], v + drag.offset[1]];
    drag.moved = true;
    changed();
    showHover(this.view, drag.id);
  }

  up(event) {
    const drag = this.drag;
    this.drag = null;
    this.svg.style.cursor = '';
    if (this.svg.hasPointerCapture(event.pointerId)) this.svg.releasePointerCapture(event.pointerId);
    if (drag && drag.kind === 'point' && drag.moved) {
      state.history.push(drag.before);
      undoButton.disabled = false;
      requestFit();
    }
  }

  wheel(event) {
    event.preventDefault();
    const [u, v] = this.toPhoto(event);
    const factor = Math.exp(Math.sign(event.deltaY) * 0.15);
    const b = this.box;
    const w = Math.min(Math.max(b.w * factor, 8), 4 * this.photo.width);
    const f = w / b.w;
    this.box = { x: u - (u - b.x) * f, y: v - (v - b.y) * f, w, h: b.h * f };
    this.layout();
  }
}

const panels = {};

function select(view, id) {
  state.selected = id == null ? null : { view, id };
  for (const panel of Object.values(panels)) panel.draw();
  preview.requestDraw();
}

function showHover(view, id) {
  const meaning = state.session.feature_points[id] || '';
  const confidence = (state.session.photos[view].confidence || {})[id];
  const p = state.points[view][id];
  const where = p ? ` at (${p[0].toFixed(1)}, ${p[1].toFixed(1)})` : ' (where the fit put it: drag it to measure it here)';
  const from = state.fit && state.fit.header.measured[id] ? `, measured on ${state.fit.header.measured[id]}` : '';
  const found = confidence ? `, found with confidence ${confidence}` : '';
  hoverLine.textContent = `${view} photo: ${id} ${meaning}${where}${found}${from}`;
}

// Something moved: the head follows now, the photos redraw.
function changed() {
  if (preview.mode === 'saved') preview.showing('preview'); // the saved head is no longer the points' head
  preview.update();
  for (const panel of Object.values(panels)) panel.draw();
  describeFit();
}

// ----------------------------------------------------------------------------- the 3-D views
const VERTEX = /* glsl */`
attribute vec2 uvFront;
attribute vec2 uvSide;
varying vec2 vFront;
varying vec2 vSide;
varying vec2 vUv;
varying vec3 vNormal;
varying vec3 vViewNormal;
void main() {
  vFront = uvFront;
  vSide = uvSide;
#ifdef USE_OWN_MAP
  vUv = uv;
#endif
  vNormal = normal;
  vViewNormal = normalMatrix * normal;
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;

const FRAGMENT = /* glsl */`
uniform sampler2D frontMap;
uniform sampler2D frontMask;
uniform sampler2D sideMap;
uniform sampler2D sideMask;
uniform sampler2D ownMap;
uniform float photo;
uniform float hasSide;
uniform vec4 color;
uniform vec3 gain;
uniform float albedoWeight;
uniform vec3 lightDirection;
varying vec2 vFront;
varying vec2 vSide;
varying vec2 vUv;
varying vec3 vNormal;
varying vec3 vViewNormal;
float inside(vec2 t) { return step(0.0, t.x) * step(t.x, 1.0) * step(0.0, t.y) * step(t.y, 1.0); }
void main() {
  vec4 base = color;
#ifdef USE_OWN_MAP
  base = texture2D(ownMap, vUv);
#endif
  if (base.a < 0.35) discard;
  vec3 colour = base.rgb;
  if (photo > 0.5) {
    // photo_texture's blend, approximately: the front photo where the surface faces it (n_z^2),
    // the side photo the rest, each inside its face mask; the head's own albedo, in the photos'
    // colour, beneath.
    vec3 n = normalize(vNormal);
    float f = max(n.z, 0.0);
    f *= f;
    float wf = f * inside(vFront) * texture2D(frontMask, vFront).r;
    float ws = hasSide * (1.0 - f) * inside(vSide) * texture2D(sideMask, vSide).r;
    colour = (wf * texture2D(frontMap, vFront).rgb + ws * texture2D(sideMap, vSide).rgb + albedoWeight * gain * colour)
      / (wf + ws + albedoWeight);
  }
  vec3 nv = normalize(vViewNormal);
  if (!gl_FrontFacing) nv = -nv;
  float light = 0.62 + 0.4 * max(dot(nv, lightDirection), 0.0);
  gl_FragColor = vec4(clamp(colour * light, 0.0, 1.0), 1.0);
}`;

function material(uniforms, defines) {
  return new THREE.ShaderMaterial({ uniforms, defines, vertexShader: VERTEX, fragmentShader: FRAGMENT,
    side: THREE.DoubleSide });
}

function loadTexture(url) {
  return new Promise((resolve, reject) => new THREE.TextureLoader().load(url, (t) => {
    t.colorSpace = THREE.NoColorSpace;
    t.generateMipmaps = false;
    t.minFilter = THREE.LinearFilter;
    t.wrapS = t.wrapT = THREE.ClampToEdgeWrapping;
    resolve(t);
  }, undefined, () => reject(new Error(`${url} could not be loaded`))));
}

const VIEWS3D = [
  { name: 'three-quarter', label: 'three-quarter', rect: [0, 0, 1, 0.58] },
  { name: 'front', label: 'front', rect: [0, 0.58, 0.5, 0.42] },
  { name: 'side', label: 'side', rect: [0.5, 0.58, 0.5, 0.42] },
];

class Preview {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
    this.renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
    this.renderer.setPixelRatio(fixedSize ? 1 : window.devicePixelRatio);
    this.renderer.setScissorTest(true);
    container.appendChild(this.renderer.domElement);
    this.orbit();
    this.scene = new THREE.Scene();
    this.background = new THREE.Color(0.16, 0.16, 0.17);
    this.cameras = VIEWS3D.map(() => new THREE.PerspectiveCamera(22, 1, 1, 1000));
    this.labels = VIEWS3D.map((v, i) => {
      const label = document.createElement('div');
      label.className = 'viewlabel';
      label.textContent = i === 0 ? `${v.label} (drag to turn)` : v.label;
      container.appendChild(label);
      return label;
    });
    this.marker = new THREE.Mesh(new THREE.SphereGeometry(1, 12, 8),
      new THREE.MeshBasicMaterial({ color: 0xe53935, depthTest: false, transparent: true, opacity: 0.85 }));
    this.marker.renderOrder = 10;
    this.marker.visible = false;
    this.scene.add(this.marker);
    this.ready = false;
    this.pending = false;
    this.parts = [];
    this.yaw = 0;
    this.pitch = 0;
    this.live = new THREE.Group(); // the preview's parts
    this.scene.add(this.live);
    this.saved = null; // the head Save wrote, as it was written (photo_texture's atlas)
  }

  // The saved .glb in place of the preview (until a point moves again), drawn with the same light.
  async showSaved(url) {
    const gltf = await new GLTFLoader().loadAsync(url);
    const shown = new Set(this.parts.map((p) => p.info.name));
    const group = new THREE.Group();
    gltf.scene.updateMatrixWorld(true);
    gltf.scene.traverse((object) => {
      if (!object.isMesh || !shown.has(object.name)) return;
      const geometry = object.geometry.clone().applyMatrix4(object.matrixWorld);
      geometry.computeVertexNormals();
      const source = object.material;
      const defines = source.map ? { USE_OWN_MAP: '' } : {};
      if (source.map) { source.map.colorSpace = THREE.NoColorSpace; source.map.needsUpdate = true; }
      const uniforms = { ...this.parts[0].mesh.material.uniforms, photo: { value: 0 }, ownMap: { value: source.map || null },
        color: { value: new THREE.Vector4(source.color.r, source.color.g, source.color.b, source.opacity) } };
      const mesh = new THREE.Mesh(geometry, material(uniforms, defines));
      mesh.frustumCulled = false;
      group.add(mesh);
    });
    if (this.saved) this.scene.remove(this.saved);
    this.saved = group;
    this.scene.add(group);
    this.showing('saved');
  }

  showing(what) {
    if (what === 'saved' && !this.saved) what = 'preview';
    this.live.visible = what === 'preview';
    if (this.saved) this.saved.visible = what === 'saved';
    this.mode = what;
    const button = document.getElementById('shown');
    button.disabled = !this.saved;
    button.textContent = what === 'saved' ? 'showing: saved head' : 'showing: preview';
    this.requestDraw();
  }

  async load(session, topologyBuffer) {
    const { header, arrays } = unpack(topologyBuffer);
    this.n = header.vertices;
    const photos = session.photos;
    const [frontMap, frontMask] = await Promise.all([loadTexture(photos.front.image), loadTexture(photos.front.mask)]);
    let sideMap = frontMap, sideMask = frontMask;
    if (photos.side) {
      [sideMap, sideMask] = await Promise.all([loadTexture(photos.side.image), loadTexture(photos.side.mask)]);
    }
    const size = (photo) => (photo ? [photo.width, photo.height] : [1, 1]);
    this.size = { front: size(photos.front), side: size(photos.side) };
    this.gain = new THREE.Vector3(1, 1, 1);
    this.light = new THREE.Vector3(-0.35, 0.45, 0.82).normalize();
    for (const info of header.parts) {
      const faces = arrays[`${info.name}.faces`];
      const renderFaces = arrays[`${info.name}.render_faces`];
      const index = arrays[`${info.name}.render_index`];
      const uv = arrays[`${info.name}.uv`];
      const geometry = new THREE.BufferGeometry();
      const r = index.length;
      geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * r), 3));
      geometry.setAttribute('normal', new THREE.BufferAttribute(new Float32Array(3 * r), 3));
      geometry.setAttribute('uvFront', new THREE.BufferAttribute(new Float32Array(2 * r), 2));
      geometry.setAttribute('uvSide', new THREE.BufferAttribute(new Float32Array(2 * r), 2));
      if (uv) geometry.setAttribute('uv', new THREE.BufferAttribute(new Float32Array(uv), 2));
      geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(renderFaces), 1));
      const defines = {};
      const uniforms = {
        frontMap: { value: frontMap }, frontMask: { value: frontMask },
        sideMap: { value: sideMap }, sideMask: { value: sideMask },
        ownMap: { value: null }, photo: { value: info.photo ? 1 : 0 }, hasSide: { value: photos.side ? 1 : 0 },
        color: { value: new THREE.Vector4(...info.color) }, gain: { value: this.gain },
        albedoWeight: { value: header.albedo_weight }, lightDirection: { value: this.light },
      };
      if (info.texture && uv) {
        uniforms.ownMap.value = await loadTexture(info.texture);
        defines.USE_OWN_MAP = '';
      }
      const mesh = new THREE.Mesh(geometry, material(uniforms, defines));
      mesh.name = info.name;
      mesh.frustumCulled = false;
      this.live.add(mesh);
      this.parts.push({ info, mesh, faces, index, offset: info.offset, count: info.vertices,
        normals: new Float32Array(3 * info.vertices) });
    }
    this.positions = new Float32Array(3 * this.n);
    this.pixels = { front: new Float32Array(2 * this.n), side: new Float32Array(2 * this.n) };
    this.loaded = true;
    this.resize();
  }

  setFit(fit) {
    const first = !this.fit;
    this.fit = fit;
    const h = fit.header;
    this.pointIds = h.feature_point_ids;
    this.pointIndex = new Map(this.pointIds.map((id, i) => [id, i]));
    this.gain.set(...h.albedo_gain);
    this.ready = true;
    if (first) this.frame();
    this.update();
  }

  // The head for the points as they are now: the fit's vertices plus, for each point moved since
  // (on either photo), its influence times its 3-D move.
  update() {
    const fit = this.fit;
    if (!fit) return;
    const { header: h, arrays: a } = fit;
    const p = this.positions, px = this.pixels;
    p.set(a.positions);
    px.front.set(a.front_pixels);
    if (a.side_pixels) px.side.set(a.side_pixels);
    this.moves = new Map();
    const start = a.influence_start, rows = a.influence_rows, weights = a.influence_weights;
    for (const [id, c] of Object.entries(h.controls)) {
      const move = [0, 0, 0];
      let any = false;
      for (const view of state.views) {
        const was = (h.points[view] || {})[id], now = state.points[view][id];
        const map = c.drag[view];
        if (!was || !now || !map) continue;
        const du = now[0] - was[0], dv = now[1] - was[1];
        if (du === 0 && dv === 0) continue;
        for (let i = 0; i < 3; i++) move[i] += map[i][0] * du + map[i][1] * dv;
        any = true;
      }
      if (!any) continue;
      this.moves.set(id, move);
      const shift = {};
      for (const view of state.views) {
        const j = c.jacobian[view];
        shift[view] = [0, 1].map((r) => j[r][0] * move[0] + j[r][1] * move[1] + j[r][2] * move[2]);
      }
      for (let k = start[c.column]; k < start[c.column + 1]; k++) {
        const v = rows[k], w = weights[k];
        p[3 * v] += w * move[0]; p[3 * v + 1] += w * move[1]; p[3 * v + 2] += w * move[2];
        for (const view of state.views) {
          px[view][2 * v] += w * shift[view][0];
          px[view][2 * v + 1] += w * shift[view][1];
        }
      }
    }
    for (const part of this.parts) this.updatePart(part);
    this.requestDraw();
  }

  updatePart(part) {
    const { mesh, faces, index, offset, normals } = part;
    const p = this.positions;
    // Area-weighted normals on the part's own (unsplit) triangles, so uv seams do not show.
    normals.fill(0);
    for (let t = 0; t < faces.length; t += 3) {
      const a = 3 * (offset + faces[t]), b = 3 * (offset + faces[t + 1]), c = 3 * (offset + faces[t + 2]);
      const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
      const vx = p[c] - p[a], vy = p[c + 1] - p[a + 1], vz = p[c + 2] - p[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      for (const q of [faces[t], faces[t + 1], faces[t + 2]]) {
        normals[3 * q] += nx; normals[3 * q + 1] += ny; normals[3 * q + 2] += nz;
      }
    }
    const g = mesh.geometry;
    const pos = g.attributes.position.array, nor = g.attributes.normal.array;
    const uf = g.attributes.uvFront.array, us = g.attributes.uvSide.array;
    const [fw, fh] = this.size.front, [sw, sh] = this.size.side;
    const pf = this.pixels.front, ps = this.pixels.side;
    for (let r = 0; r < index.length; r++) {
      const q = index[r], v = offset + q;
      pos[3 * r] = p[3 * v]; pos[3 * r + 1] = p[3 * v + 1]; pos[3 * r + 2] = p[3 * v + 2];
      const nx = normals[3 * q], ny = normals[3 * q + 1], nz = normals[3 * q + 2];
      const l = Math.hypot(nx, ny, nz) || 1;
      nor[3 * r] = nx / l; nor[3 * r + 1] = ny / l; nor[3 * r + 2] = nz / l;
      uf[2 * r] = pf[2 * v] / fw; uf[2 * r + 1] = 1 - pf[2 * v + 1] / fh;
      us[2 * r] = ps[2 * v] / sw; us[2 * r + 1] = 1 - ps[2 * v + 1] / sh;
    }
    for (const name of ['position', 'normal', 'uvFront', 'uvSide']) g.attributes[name].needsUpdate = true;
  }

  // A feature point of the head now: on its vertex, else where the fit put it plus its move.
  featurePoint(id) {
    const i = this.pointIndex.get(id);
    if (i === undefined) return null;
    const a = this.fit.arrays, v = a.feature_point_vertex[i];
    if (v >= 0) return [this.positions[3 * v], this.positions[3 * v + 1], this.positions[3 * v + 2]];
    const move = this.moves.get(id) || [0, 0, 0];
    return [0, 1, 2].map((k) => a.feature_points[3 * i + k] + move[k]);
  }

  // Where the head's point falls on a photo now.
  landed(view, id) {
    const i = this.pointIndex.get(id);
    const base = this.fit && (this.fit.header.landed[view] || {})[id];
    if (i === undefined || !base) return null;
    const v = this.fit.arrays.feature_point_vertex[i];
    if (v >= 0) return [this.pixels[view][2 * v], this.pixels[view][2 * v + 1]];
    const move = this.moves.get(id), c = this.fit.header.controls[id];
    if (!move || !c) return base;
    const j = c.jacobian[view];
    return [0, 1].map((r) => base[r] + j[r][0] * move[0] + j[r][1] * move[1] + j[r][2] * move[2]);
  }

  // On the side photo only the points of the side it shows (and the midline's).
  visibleOn(view, id) {
    if (view !== 'side') return true;
    const p = this.featurePoint(id);
    const width = this.extent || 1;
    return p && (p[0] - this.centre.x) * this.fit.header.side_from > -0.02 * width;
  }

  // Cameras framing the head's feature points: front, the side the side photo shows, between them.
  frame() {
    const box = new THREE.Box3();
    const a = this.fit.arrays.feature_points;
    for (let i = 0; i < a.length; i += 3) box.expandByPoint(new THREE.Vector3(a[i], a[i + 1], a[i + 2]));
    this.centre = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3());
    this.extent = Math.max(size.x, size.y, size.z);
    this.placeCameras();
  }

  placeCameras() {
    const side = this.fit.header.side_from;
    const distance = 1.45 * this.extent / (2 * Math.tan(THREE.MathUtils.degToRad(11)));
    const angles = { 'three-quarter': side * Math.PI / 4 + this.yaw, front: 0, side: side * Math.PI / 2 };
    VIEWS3D.forEach((view, i) => {
      const camera = this.cameras[i], t = angles[view.name], p = i === 0 ? this.pitch : 0;
      camera.position.set(this.centre.x + distance * Math.sin(t) * Math.cos(p), this.centre.y + distance * Math.sin(p),
        this.centre.z + distance * Math.cos(t) * Math.cos(p));
      camera.near = distance / 10; camera.far = distance * 10;
      camera.lookAt(this.centre);
      camera.updateProjectionMatrix();
    });
  }

  // Dragging in the large view turns it about the head; a double click there turns it back.
  orbit() {
    const canvas = this.renderer.domElement;
    let from = null;
    const inLarge = (e) => {
      const r = canvas.getBoundingClientRect(), [x, y, w, h] = VIEWS3D[0].rect;
      const u = (e.clientX - r.left) / r.width, v = (e.clientY - r.top) / r.height;
      return u >= x && u <= x + w && v >= y && v <= y + h;
    };
    canvas.addEventListener('pointerdown', (e) => {
      if (!this.ready || !inLarge(e)) return;
      from = [e.clientX, e.clientY, this.yaw, this.pitch];
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointermove', (e) => {
      if (!from) return;
      this.yaw = from[2] - (e.clientX - from[0]) * 0.01;
      this.pitch = Math.max(-1.2, Math.min(1.2, from[3] + (e.clientY - from[1]) * 0.01));
      this.placeCameras();
      this.requestDraw();
    });
    canvas.addEventListener('pointerup', () => { from = null; });
    canvas.addEventListener('dblclick', (e) => {
      if (!this.ready || !inLarge(e)) return;
      this.yaw = 0; this.pitch = 0;
      this.placeCameras();
      this.requestDraw();
    });
  }

  resize() {
    const [w, h] = [this.container.clientWidth, this.container.clientHeight];
    this.renderer.setSize(w, h);
    this.width = w; this.height = h;
    VIEWS3D.forEach((view, i) => {
      const [x, y, vw, vh] = view.rect;
      Object.assign(this.labels[i].style, { left: `${x * w}px`, top: `${y * h}px` });
      this.cameras[i].aspect = (vw * w) / Math.max(vh * h, 1);
      this.cameras[i].updateProjectionMatrix();
    });
    this.requestDraw();
  }

  requestDraw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => { this.pending = false; this.draw(); });
  }

  draw() {
    const { width: w, height: h } = this;
    const selected = state.selected && this.ready ? this.featurePoint(state.selected.id) : null;
    this.marker.visible = !!selected;
    if (selected) {
      this.marker.position.set(...selected);
      this.marker.scale.setScalar(0.012 * this.extent);
    }
    VIEWS3D.forEach((view, i) => {
      const [x, y, vw, vh] = view.rect;
      const left = Math.round(x * w), bottom = Math.round((1 - y - vh) * h);
      const width = Math.round(vw * w), height = Math.round(vh * h);
      this.renderer.setViewport(left, bottom, width, height);
      this.renderer.setScissor(left, bottom, width, height);
      this.renderer.setClearColor(i === 0 ? this.background : new THREE.Color(0.19, 0.19, 0.2));
      this.renderer.clear();
      if (this.ready) this.renderer.render(this.scene, this.cameras[i]);
    });
  }

  vertices(name) {
    const part = this.parts.find((p) => p.info.name === name);
    if (!part) throw new Error(`no part ${name}`);
    return Array.from(this.positions.subarray(3 * part.offset, 3 * (part.offset + part.count)));
  }
}

const preview = new Preview(document.getElementById('views'));

// ------------------------------------------------------------------------------ fit and save
let newestShown = 0;
let fitWaiters = [];

async function requestFit() {
  state.posted++;
  state.error = null;
  describeFit();
  try {
    const response = await fetchOk('fit', { method: 'POST', body: JSON.stringify(state.points) });
    const fit = unpack(await response.arrayBuffer());
    if (fit.header.generation > newestShown) {
      newestShown = fit.header.generation;
      state.fit = fit;
      if (preview.loaded) preview.setFit(fit); // else start() gives it once the head has loaded
      for (const panel of Object.values(panels)) panel.draw();
    }
  } catch (err) {
    state.error = String(err.message || err);
  } finally {
    state.posted--;
    describeFit();
    if (state.posted === 0) { const waiting = fitWaiters; fitWaiters = []; waiting.forEach((r) => r()); }
  }
}

async function save() {
  if (state.saving) return null;
  state.saving = true;
  state.error = null;
  saveButton.disabled = true;
  describeFit();
  const key = pointsKey(state.points);
  try {
    const response = await fetchOk('save', { method: 'POST', body: JSON.stringify(state.points) });
    const result = await response.json();
    state.savedKey = key;
    state.saving = false;
    describeFit();
    const since = key === pointsKey(state.points) ? '' : ' - changed since';
    setStatus(`saved ${result.written.join(', ')} (${result.seconds.toFixed(1)} s)${since}`);
    if (result.glb && key === pointsKey(state.points)) await preview.showSaved(`${result.glb}?${Date.now()}`);
    return result;
  } catch (err) {
    state.saving = false;
    state.error = String(err.message || err);
    describeFit();
    throw err;
  } finally {
    saveButton.disabled = false;
  }
}

function undo() {
  if (!state.history.length) return;
  state.points = state.history.pop();
  undoButton.disabled = !state.history.length;
  changed();
  requestFit();
}

function reset() {
  remember();
  state.points = copyPoints(state.session.points);
  changed();
  requestFit();
}

// ---------------------------------------------------------------------------------- controls
saveButton.addEventListener('click', () => save().catch(() => {}));
undoButton.addEventListener('click', undo);
document.getElementById('reset').addEventListener('click', reset);
document.getElementById('shown').addEventListener('click',
  () => preview.showing(preview.mode === 'saved' ? 'preview' : 'saved'));
for (const [id, hidden] of [['labels', 'nolabels'], ['prior', 'noprior']]) {
  document.getElementById(id).addEventListener('change', (e) => document.body.classList.toggle(hidden, !e.target.checked));
}
document.body.classList.add('noprior');

let nudged = null;
window.addEventListener('keydown', (e) => {
  if ((e.ctrlKey || e.metaKey) && e.key === 's') { e.preventDefault(); save().catch(() => {}); return; }
  if ((e.ctrlKey || e.metaKey) && e.key === 'z') { e.preventDefault(); undo(); return; }
  const sel = state.selected;
  if (!sel || !state.points[sel.view][sel.id]) return;
  if (e.key === 'Delete' || e.key === 'Backspace') {
    remember();
    delete state.points[sel.view][sel.id];
    select(null);
    changed();
    requestFit();
    return;
  }
  const step = e.shiftKey ? 0.25 : 1;
  const arrows = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
  if (!(e.key in arrows)) return;
  e.preventDefault();
  if (!nudged) remember();
  const p = state.points[sel.view][sel.id];
  p[0] += arrows[e.key][0]; p[1] += arrows[e.key][1];
  changed();
  clearTimeout(nudged);
  nudged = setTimeout(() => { nudged = null; requestFit(); }, 600); // one fit for a run of nudges
});
window.addEventListener('beforeunload', (e) => {
  if (state.session && pointsKey(state.points) !== state.savedKey && state.history.length) {
    e.preventDefault();
    e.returnValue = '';
  }
});
window.addEventListener('resize', () => {
  preview.resize();
  for (const panel of Object.values(panels)) panel.home();
});

// ------------------------------------------------------------------------------------- start
async function start() {
  if (fixedSize) {
    document.body.classList.add('fixed');
    Object.assign(document.body.style, { width: `${fixedSize[0]}px`, height: `${fixedSize[1]}px` });
  }
  const session = await (await fetchOk(config.session)).json();
  state.session = session;
  state.views = Object.keys(session.photos);
  state.points = copyPoints(session.points);
  state.savedKey = null;
  document.getElementById('title').textContent = `fapplayer fit - ${session.outputs.mesh}`;
  const outputs = [session.outputs.mesh, session.outputs.fdp, ...Object.values(session.outputs.points)];
  saveButton.title = `write ${outputs.join(', ')} (Ctrl+S)`;
  const photos = document.getElementById('photos');
  for (const view of state.views) panels[view] = new PhotoPanel(view, session.photos[view], photos);
  for (const panel of Object.values(panels)) panel.home();
  const notes = state.views.flatMap((v) => session.photos[v].warnings.map((w) => `${v} photo: ${w}`));
  if (notes.length) warningLine.textContent = `warning: ${notes.join(' | ')}`;
  const fitted = requestFit(); // the first fit runs while the head's topology and textures load
  await preview.load(session, await (await fetchOk('topology.bin')).arrayBuffer());
  await fitted;
  if (state.fit) { preview.setFit(state.fit); changed(); }
  saveButton.disabled = false;
  if (state.error) throw new Error(state.error);
}

// What tests (and the curious, from the console) can ask the page.
window.studioInternals = { preview, panels, state, requestFit }; // for benchmarks/bench_studio.py
window.studio = {
  ready: start().then(() => true, (err) => { setStatus(String(err.message || err), 'error'); throw err; }),
  state,
  points: () => copyPoints(state.points),
  // The screen position of a point's marker (a real pointer can then drag it).
  client: (view, u, v) => panels[view].toClient(u, v),
  // Resolves when no fit is on its way (the head shown is the fit of the points shown).
  settled: () => (state.posted === 0 ? Promise.resolve() : new Promise((r) => fitWaiters.push(r))),
  fitted: () => state.fit && { generation: state.fit.header.generation, points: state.fit.header.points,
    measured: state.fit.header.measured },
  vertices: (name) => preview.vertices(name),
  featurePoint: (id) => preview.featurePoint(id),
  landed: (view, id) => preview.landed(view, id),
  select: (view, id) => { select(view, id); if (id != null) showHover(view, id); },
  save,
  undo,
  draw: () => { preview.draw(); return true; },
};
