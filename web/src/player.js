// The motion player of the report and study pages: BVH text -> three.js skeleton (its
// BVHLoader), drawn as the shaded body of web/src/body_style.json (the look `llanim render` gives
// its videos) in a WebGL view (or, where the browser has no WebGL, as thick lines on a 2D canvas),
// and a shared playback clock that follows the clip's audio so that every view,
// the caption track and the scrub bar show the same instant.
import * as THREE from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { mergeGeometries } from 'three/examples/jsm/utils/BufferGeometryUtils.js';
import { style, styleColor, standingHeight, bodySegments, cameraPlacement, lightDirection, shadowOpacity } from './body.js';

// Joints of a BVH file as BVHLoader builds them: ROOT, JOINT and End Site nodes.
export function countBvhJoints(text) {
  return (text.match(/^\s*(ROOT|JOINT|End Site)\b/gm) || []).length;
}

// Whether WebGL runs on the CPU (SwiftShader, llvmpipe: headless chromium, machines without a
// GPU driver), asked once of a throwaway context. There every pixel's shader runs in software,
// and multisampling runs it for each sample: the views then draw without it.
let softwareGL = null;
function isSoftwareGL() {
  if (softwareGL === null) {
    softwareGL = false;
    try {
      const gl = document.createElement('canvas').getContext('webgl2') || document.createElement('canvas').getContext('webgl');
      const info = gl && gl.getExtension('WEBGL_debug_renderer_info');
      const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : '';
      softwareGL = /swiftshader|llvmpipe|software|softpipe/i.test(name);
      const lose = gl && gl.getExtension('WEBGL_lose_context');
      if (lose) lose.loseContext();
    } catch (e) {
      softwareGL = false;
    }
  }
  return softwareGL;
}

function webglRenderer(canvas) {
  try {
    return new THREE.WebGLRenderer({ canvas, antialias: !isSoftwareGL(), alpha: true, stencil: true, preserveDrawingBuffer: true });
  } catch (e) {
    return null;
  }
}

const UP = new THREE.Vector3(0, 1, 0);

// The body's shading, the json's light as written: colour x (ambient + diffuse max(0, n.l)) plus
// specular max(0, n.h)^shininess (Blinn), per pixel, in world space, the colours per vertex.
// A shader of its own rather than MeshPhongMaterial: the json's formula exactly (three.js's is
// normalised Blinn-Phong with its lights divided by pi), and less work per pixel, which software
// WebGL runs on the CPU (docs/report.md). The floor is not in the depth buffer (it is the
// backdrop), so a foot below it is cut here.
function bodyMaterial() {
  const l = style.light;
  return new THREE.ShaderMaterial({
    vertexColors: true,
    uniforms: {
      toLight: { value: lightDirection().negate() },
      floorY: { value: -Infinity },
    },
    vertexShader: `
      varying vec3 vColor, vNormal, vWorld;
      void main() {
        vColor = color;
        vNormal = normal;
        vec4 world = modelMatrix * vec4(position, 1.0);   // the identity: posed on the CPU
        vWorld = world.xyz;
        gl_Position = projectionMatrix * viewMatrix * world;
      }`,
    fragmentShader: `
      uniform vec3 toLight;
      uniform float floorY;
      varying vec3 vColor, vNormal, vWorld;
      void main() {
        if (vWorld.y < floorY) discard;
        vec3 n = normalize(vNormal);
        vec3 h = normalize(toLight + normalize(cameraPosition - vWorld));
        float lit = max(dot(n, toLight), 0.0);
        vec3 c = vColor * (${l.ambient.toFixed(6)} + ${l.diffuse.toFixed(6)} * lit)
               + ${l.specular.toFixed(6)} * (lit > 0.0 ? pow(max(dot(n, h), 0.0), ${l.shininess.toFixed(6)}) : 0.0);
        gl_FragColor = vec4(c, 1.0);
        #include <colorspace_fragment>
      }`,
  });
}

// The floor's checker (two by two tiles, repeated), in the json's two shades. Mipmapped so that
// far tiles blend to their mean instead of shimmering.
function checkerTexture() {
  const n = 16, data = new Uint8Array(4 * 4 * n * n);
  const light = styleColor(style.color.floor_light).getStyle(), dark = styleColor(style.color.floor_dark).getStyle();
  const shade = (css) => css.match(/\d+/g).map(Number);
  const [l, d] = [shade(light), shade(dark)];
  for (let y = 0; y < 2 * n; y++)
    for (let x = 0; x < 2 * n; x++) {
      const c = ((x < n) !== (y < n)) ? d : l, i = 4 * (y * 2 * n + x);
      data.set([c[0], c[1], c[2], 255], i);
    }
  const t = new THREE.DataTexture(data, 2 * n, 2 * n);
  t.colorSpace = THREE.SRGBColorSpace;
  t.wrapS = t.wrapT = THREE.RepeatWrapping;
  t.magFilter = THREE.NearestFilter;
  t.minFilter = THREE.LinearMipmapLinearFilter;
  t.generateMipmaps = true;
  t.anisotropy = 4;
  t.needsUpdate = true;
  return t;
}

// One figure in its own canvas, drawn as web/src/body_style.json says (see body.js): lit capsules
// for the segments, a head sphere, on a checkered floor with the body's shadow; without WebGL the
// same segments as thick round-capped lines on a 2D canvas. `label` is shown under it.
export class SkeletonView {
  constructor(parent, label, bvhText) {
    let parsed;
    try {
      parsed = new BVHLoader().parse(bvhText);
    } catch (e) {
      throw new Error(`${label}: not a readable BVH (${e.message})`);
    }
    this.label = label;
    this.skeleton = parsed.skeleton;
    this.clip = parsed.clip;
    const times = this.clip.tracks.length ? this.clip.tracks[0].times : [0];
    this.frameTime = times.length > 1 ? times[1] - times[0] : 1 / 30;
    this.frames = times.length;
    this.duration = this.clip.duration;
    this.frame = 0;
    this.shownFrame = null;

    this.root = this.skeleton.bones[0];
    this.group = new THREE.Group();
    this.group.add(this.root);
    // The rest pose (as parsed: offsets, no rotation) gives the standing height and the segments.
    this.group.updateMatrixWorld(true);
    this.height = standingHeight(this.skeleton.bones) || 1;
    this.segments = bodySegments(this.skeleton.bones, this.height);
    this.mixer = new THREE.AnimationMixer(this.root);
    this.mixer.clipAction(this.clip).play();

    this.el = document.createElement('figure');
    this.el.className = 'view';
    this.canvas = document.createElement('canvas');
    this.canvas.width = 300;
    this.canvas.height = 380;
    const caption = document.createElement('figcaption');
    caption.textContent = label;
    this.el.append(this.canvas, caption);
    parent.append(this.el);

    this.fit();
    this.camera = new THREE.PerspectiveCamera(style.camera.fov_deg, this.canvas.width / this.canvas.height, 1, 10);
    this.renderer = webglRenderer(this.canvas);
    if (this.renderer) this.buildScene();
    else this.ctx = this.canvas.getContext('2d');
    this.frameCamera(this.box);
  }

  buildScene() {
    const H = this.height, light = style.light;
    // Two scenes: the backdrop (background and floor) does not move, so it is drawn once per
    // camera and shown as the canvas's CSS background; every frame draws only the body and its
    // shadow over a transparent clear. Software WebGL pays per pixel drawn, and the floor fills
    // most of the view.
    this.scene = new THREE.Scene();
    this.backdrop = new THREE.Scene();
    this.backdrop.background = styleColor(style.color.background);
    this.renderer.setClearColor(0x000000, 0);

    // The body: every segment a capsule (CapsuleGeometry along Y, of the segment's rest length)
    // or a head sphere, all merged into one mesh whose vertices pose() moves each frame, each
    // segment's by the transform from its two joints. One draw call and no skinning on the GPU:
    // several views play at once, on software WebGL where every triangle costs (docs/report.md).
    // The shadow casts from a coarser copy without the fingers (their shadows are a pixel wide).
    const a = new THREE.Vector3(), b = new THREE.Vector3();
    for (const s of this.segments) {
      a.setFromMatrixPosition(s.from.matrixWorld);
      b.setFromMatrixPosition(s.to.matrixWorld);
      s.length = a.distanceTo(b);
    }
    const lit = (s) => {
      if (s.kind === 'sphere') return new THREE.SphereGeometry(s.radius, 10, 7);       // 120 triangles
      if (s.part === 'finger') return new THREE.CapsuleGeometry(s.radius, s.length, 1, 3);  // 30
      if (s.part === 'hand') return new THREE.CapsuleGeometry(s.radius, s.length, 1, 5);    // 50
      return new THREE.CapsuleGeometry(s.radius, s.length, 1, 7);                          // 70
    };
    const caster = (s) => {
      if (s.part === 'finger') return null;
      if (s.kind === 'sphere') return new THREE.SphereGeometry(s.radius, 8, 5);
      return new THREE.CapsuleGeometry(s.radius, s.length, 1, 5);
    };
    this.bodyLayer = this.mergedSegments(lit, true);
    this.shadowLayer = this.mergedSegments(caster, false);
    this.body = new THREE.Mesh(this.bodyLayer.geometry, bodyMaterial());
    this.body.frustumCulled = false;   // the camera frames the whole clip anyway

    // The floor: unlit tiles of floor_tile x height, aligned to the world's origin.
    const size = 40 * H, tile = style.floor_tile * H;
    this.floorTexture = checkerTexture();
    this.floorTexture.repeat.set(size / (2 * tile), size / (2 * tile));
    const plane = new THREE.PlaneGeometry(size, size);
    plane.rotateX(-Math.PI / 2);
    this.floor = new THREE.Mesh(plane, new THREE.MeshBasicMaterial({ map: this.floorTexture }));

    // The shadow: the same body flattened onto the floor along the light (the mesh's matrix is
    // that projection), a black layer whose opacity leaves color.shadow of the floor's shade. The
    // stencil lets each floor pixel darken once where limbs' shadows overlap. Cheaper than a shadow
    // map, which would draw the body a second time into its own target and filter it over the
    // whole floor.
    this.bodyShadow = new THREE.Mesh(this.shadowLayer.geometry, new THREE.MeshBasicMaterial({
      color: 0x000000, transparent: true, opacity: shadowOpacity(), depthWrite: false,
      polygonOffset: true, polygonOffsetFactor: -2, polygonOffsetUnits: -2,
      stencilWrite: true, stencilRef: 1, stencilFunc: THREE.NotEqualStencilFunc, stencilZPass: THREE.ReplaceStencilOp }));
    this.bodyShadow.frustumCulled = false;
    this.bodyShadow.matrixAutoUpdate = false;
    this.backdrop.add(this.floor);
    this.scene.add(this.body, this.bodyShadow);

    this.placeFloor();
  }

  // The floor at this clip's lowest joint, its tiles kept on the world grid, and the shadow's
  // projection onto it.
  placeFloor() {
    const H = this.height, tile = style.floor_tile * H, size = 40 * H;
    const c = this.box.getCenter(new THREE.Vector3());
    const y0 = this.box.min.y;
    this.floor.position.set(c.x, y0, c.z);
    this.body.material.uniforms.floorY.value = y0;
    // Plane UV u runs along +x from c.x - size/2, v along -z from c.z + size/2.
    this.floorTexture.offset.set((c.x - size / 2) / (2 * tile), -(c.z + size / 2) / (2 * tile));
    // p -> p - L (p.y - y0) / L.y: along the light direction L down to the plane Y = y0.
    const L = lightDirection(), sx = L.x / L.y, sz = L.z / L.y;
    this.bodyShadow.matrix.set(1, -sx, 0, sx * y0,
                               0, 0, 0, y0,
                               0, -sz, 1, sz * y0,
                               0, 0, 0, 1);
    this.bodyShadow.matrixWorldNeedsUpdate = true;
  }

  // Points the camera at `box` (views compared side by side share one, so that sizes compare),
  // as the json's camera rules say.
  frameCamera(box) {
    this.view = box.clone();
    const place = cameraPlacement(box, this.canvas.width / this.canvas.height);
    this.camera.fov = place.fov;
    this.camera.near = place.distance / 20;
    this.camera.far = place.distance + 25 * this.height;
    this.camera.position.copy(place.position);
    this.camera.lookAt(place.target);
    this.camera.updateProjectionMatrix();
    this.camera.updateMatrixWorld();
    this.backdropStale = true;
    this.shownFrame = null;
    this.setTime(0);
  }

  // The bounding box of the joints over the clip (every frame, at most 600 of them), so the
  // camera never loses them; its lowest point is the floor.
  fit() {
    this.box = new THREE.Box3();
    const p = new THREE.Vector3();
    const n = Math.min(this.frames, 600);
    for (let k = 0; k < n; k++) {
      this.mixer.setTime(n > 1 ? (this.duration * k) / (n - 1) : 0);
      this.group.updateMatrixWorld(true);
      for (const b of this.skeleton.bones) this.box.expandByPoint(p.setFromMatrixPosition(b.matrixWorld));
    }
    if (this.box.isEmpty()) this.box.set(new THREE.Vector3(-50, 0, -50), new THREE.Vector3(50, 180, 50));
  }

  // Shows the motion's frame nearest to t. Only a new frame is drawn: between two of the clip's
  // frames (30 a second) the picture would not change, and paused it is already there.
  setTime(t) {
    const tt = Math.min(Math.max(t, 0), this.duration);
    this.frame = Math.min(this.frames - 1, Math.round(tt / this.frameTime));
    if (this.frame === this.shownFrame) return;
    this.shownFrame = this.frame;
    this.mixer.setTime(Math.min(this.frame * this.frameTime, this.duration));
    this.group.updateMatrixWorld(true);
    this.render();
  }

  // Each segment's vertices moved by the transform from its two joints' world positions: centred
  // between them, its axis along them, stretched if the segment's length differs from the rest
  // pose's (position channels); normals turned with it.
  pose() {
    const a = new THREE.Vector3(), b = new THREE.Vector3(), d = new THREE.Vector3();
    const q = new THREE.Quaternion(), scale = new THREE.Vector3(), m = new THREE.Matrix4(), rot = new THREE.Matrix4();
    const layers = [this.bodyLayer, this.shadowLayer];
    for (const [i, s] of this.segments.entries()) {
      a.setFromMatrixPosition(s.from.matrixWorld);
      b.setFromMatrixPosition(s.to.matrixWorld);
      d.subVectors(b, a);
      const len = d.length();
      a.addScaledVector(d, 0.5);
      q.setFromUnitVectors(UP, len > 0 ? d.divideScalar(len) : UP);
      if (s.kind === 'sphere') q.identity();
      scale.set(1, s.kind === 'capsule' && s.length > 0 ? len / s.length : 1, 1);
      const e = m.compose(a, q, scale).elements;
      // Normals turn with the rotation alone (the stretch is ~1: segments keep their lengths).
      const r = rot.makeRotationFromQuaternion(q).elements;
      for (const layer of layers) {
        const [from, to] = layer.ranges[i];
        const P = layer.geometry.attributes.position.array, P0 = layer.restPositions;
        for (let k = 3 * from; k < 3 * to; k += 3) {
          const x = P0[k], y = P0[k + 1], z = P0[k + 2];
          P[k] = e[0] * x + e[4] * y + e[8] * z + e[12];
          P[k + 1] = e[1] * x + e[5] * y + e[9] * z + e[13];
          P[k + 2] = e[2] * x + e[6] * y + e[10] * z + e[14];
        }
        if (!layer.restNormals) continue;
        const N = layer.geometry.attributes.normal.array, N0 = layer.restNormals;
        for (let k = 3 * from; k < 3 * to; k += 3) {
          const u = N0[k], v = N0[k + 1], w = N0[k + 2];
          N[k] = r[0] * u + r[4] * v + r[8] * w;
          N[k + 1] = r[1] * u + r[5] * v + r[9] * w;
          N[k + 2] = r[2] * u + r[6] * v + r[10] * w;
        }
      }
    }
    for (const layer of layers) {
      layer.geometry.attributes.position.needsUpdate = true;
      if (layer.restNormals) layer.geometry.attributes.normal.needsUpdate = true;
    }
  }

  // The segments' geometries (shape(segment): a geometry along Y centred at the origin, or null
  // for none) merged into one, with each segment's vertex range and the rest positions (and
  // normals, with colours per vertex, when `shaded`) that pose() transforms.
  mergedSegments(shape, shaded) {
    const parts = [], ranges = [];
    let start = 0;
    for (const s of this.segments) {
      const g = shape(s);
      if (!g) {
        ranges.push([start, start]);
        continue;
      }
      g.deleteAttribute('uv');
      if (!shaded) g.deleteAttribute('normal');
      const n = g.attributes.position.count;
      if (shaded) {
        const c = styleColor(s.color), color = new Float32Array(3 * n);
        for (let k = 0; k < n; k++) color.set([c.r, c.g, c.b], 3 * k);
        g.setAttribute('color', new THREE.BufferAttribute(color, 3));
      }
      ranges.push([start, start + n]);
      start += n;
      parts.push(g);
    }
    const geometry = mergeGeometries(parts);
    for (const g of parts) g.dispose();
    geometry.attributes.position.setUsage(THREE.DynamicDrawUsage);
    if (shaded) geometry.attributes.normal.setUsage(THREE.DynamicDrawUsage);
    return {
      geometry, ranges,
      restPositions: geometry.attributes.position.array.slice(),
      restNormals: shaded ? geometry.attributes.normal.array.slice() : null,
    };
  }

  render() {
    if (this.renderer) {
      this.pose();
      if (this.backdropStale) {
        this.renderer.render(this.backdrop, this.camera);
        this.canvas.style.backgroundImage = `url(${this.canvas.toDataURL()})`;
        this.canvas.style.backgroundSize = '100% 100%';
        this.backdropStale = false;
      }
      this.renderer.render(this.scene, this.camera);
      return;
    }
    this.render2d();
  }

  // Without WebGL: the same camera, each segment a round-capped line as thick as its capsule at
  // its depth (heads a disc), far ones first so that near limbs cover far ones; the floor a plain
  // band below the horizon.
  render2d() {
    const ctx = this.ctx, w = this.canvas.width, h = this.canvas.height;
    ctx.fillStyle = styleColor(style.color.background).getStyle();
    ctx.fillRect(0, 0, w, h);
    const tanHalf = Math.tan(THREE.MathUtils.degToRad(this.camera.fov) / 2), focal = h / 2 / tanHalf;
    const horizon = h / 2 - focal * Math.tan(THREE.MathUtils.degToRad(style.camera.elevation_deg));
    ctx.fillStyle = styleColor(style.color.floor_light).getStyle();
    ctx.fillRect(0, Math.max(0, horizon), w, h);
    const view = this.camera.matrixWorldInverse;
    const a = new THREE.Vector3(), b = new THREE.Vector3();
    const toScreen = (v) => [w / 2 + (focal * v.x) / -v.z, h / 2 - (focal * v.y) / -v.z];
    const items = [];
    for (const s of this.segments) {
      a.setFromMatrixPosition(s.from.matrixWorld).applyMatrix4(view);
      b.setFromMatrixPosition(s.to.matrixWorld).applyMatrix4(view);
      const depth = -(a.z + b.z) / 2;
      if (depth <= 0 || a.z >= 0 || b.z >= 0) continue;
      items.push({ s, depth, p: toScreen(a), q: toScreen(b) });
    }
    items.sort((x, y) => y.depth - x.depth);
    ctx.lineCap = 'round';
    for (const { s, depth, p, q } of items) {
      const r = (focal * s.radius) / depth;
      ctx.fillStyle = ctx.strokeStyle = styleColor(s.color).getStyle();
      if (s.kind === 'sphere') {
        ctx.beginPath();
        ctx.arc((p[0] + q[0]) / 2, (p[1] + q[1]) / 2, r, 0, 2 * Math.PI);
        ctx.fill();
      } else {
        ctx.lineWidth = Math.max(1, 2 * r);
        ctx.beginPath();
        ctx.moveTo(p[0], p[1]);
        ctx.lineTo(q[0], q[1]);
        ctx.stroke();
      }
    }
  }

  get joints() {
    return this.skeleton.bones.length;
  }

  // Frees the view's GPU buffers and its context now (the study pages make a view per screen, and
  // a page may hold only so many WebGL contexts).
  dispose() {
    if (!this.renderer) return;
    for (const o of [this.body, this.bodyShadow, this.floor]) {
      o.geometry.dispose();
      o.material.dispose();
    }
    this.floorTexture.dispose();
    this.renderer.dispose();
    this.renderer.forceContextLoss();
  }
}

// The clock every view follows: the audio element's time while it plays, else a wall clock (no
// audio file, or a browser that refuses to play it).
export class Playback {
  constructor(audio, duration) {
    this.audio = audio;
    this.duration = duration;
    this.rate = 1;
    this.playing = false;
    this.t0 = 0;
    this.start = 0;
    this.silent = !audio;
    if (audio) audio.addEventListener('error', () => (this.silent = true));
  }

  get time() {
    if (!this.silent) return this.audio.currentTime;
    if (!this.playing) return this.t0;
    return Math.min(this.duration, this.t0 + ((performance.now() - this.start) / 1000) * this.rate);
  }

  async play() {
    if (this.time >= this.duration - 1e-3) this.seek(0);
    this.playing = true;
    this.t0 = this.time;
    this.start = performance.now();
    if (!this.silent) {
      this.audio.playbackRate = this.rate;
      try {
        await this.audio.play();
      } catch (e) {
        this.silent = true;   // e.g. no audio output: play on the wall clock
        this.start = performance.now();
      }
    }
  }

  pause() {
    this.t0 = this.time;
    this.playing = false;
    if (this.audio) this.audio.pause();
  }

  seek(t) {
    this.t0 = Math.min(Math.max(t, 0), this.duration);
    this.start = performance.now();
    if (this.audio && Number.isFinite(this.audio.duration || NaN)) this.audio.currentTime = this.t0;
    else if (this.audio) this.audio.currentTime = this.t0;
  }

  setRate(r) {
    this.t0 = this.time;
    this.start = performance.now();
    this.rate = r;
    if (this.audio) this.audio.playbackRate = r;
  }

  // True once a playing clip has reached its end (the clock then stops there).
  tick() {
    if (this.playing && this.time >= this.duration - 1e-3) {
      this.pause();
      this.t0 = this.duration;
      return true;
    }
    return false;
  }
}

// The words around time t, the one being spoken marked. words: [[start, end, text], ...].
export function renderCaption(el, words, t) {
  el.textContent = '';
  if (!words || !words.length) return;
  for (const [s, e, text] of words) {
    if (e < t - 2.5 || s > t + 2.5) continue;
    const span = document.createElement('span');
    span.textContent = text + ' ';
    if (s <= t && t < e) span.className = 'now';
    el.append(span);
  }
}

// A group of views sharing one clock, with play/pause, scrub bar, speed and captions.
export class Stage {
  // systems: [{label, bvh}]; the views share one camera framing. Every view draws the same body
  // (body_style.json's colours), so that only the labels and the motion tell systems apart.
  constructor(parent, { systems, audioSrc, words, showControls = true, onEnded = null }) {
    this.el = document.createElement('div');
    this.el.className = 'stage';
    const views = document.createElement('div');
    views.className = 'views';
    this.el.append(views);
    parent.append(this.el);
    this.views = systems.map((s) => new SkeletonView(views, s.label, s.bvh));
    const all = new THREE.Box3();
    for (const v of this.views) all.union(v.box);
    for (const v of this.views) v.frameCamera(all);
    this.duration = Math.max(...this.views.map((v) => v.duration));
    this.audio = null;
    if (audioSrc) {
      this.audio = document.createElement('audio');
      this.audio.src = audioSrc;
      this.audio.preload = 'auto';
      this.el.append(this.audio);
    }
    this.clock = new Playback(this.audio, this.duration);
    this.words = words;
    this.onEnded = onEnded;
    this.ended = false;
    this.draws = 0;   // updates and the time their views took to draw (state().draw_ms: the mean)
    this.drawMs = 0;

    const bar = document.createElement('div');
    bar.className = 'controls';
    this.playButton = document.createElement('button');
    this.playButton.className = 'play';
    this.playButton.textContent = 'Play';
    this.playButton.onclick = () => (this.clock.playing ? this.pause() : this.play());
    this.scrub = document.createElement('input');
    Object.assign(this.scrub, { type: 'range', min: 0, max: this.duration, step: 1 / 30, value: 0, className: 'scrub' });
    this.scrub.oninput = () => this.seek(parseFloat(this.scrub.value));
    this.timeLabel = document.createElement('span');
    this.timeLabel.className = 'time';
    this.speed = document.createElement('select');
    this.speed.className = 'speed';
    for (const r of [0.25, 0.5, 1, 1.5, 2]) {
      const o = document.createElement('option');
      o.value = r;
      o.textContent = r + 'x';
      if (r === 1) o.selected = true;
      this.speed.append(o);
    }
    this.speed.onchange = () => this.clock.setRate(parseFloat(this.speed.value));
    bar.append(this.playButton, this.scrub, this.timeLabel, this.speed);
    if (!showControls) {
      this.scrub.hidden = true;
      this.speed.hidden = true;
    }
    this.caption = document.createElement('div');
    this.caption.className = 'caption';
    this.el.append(bar, this.caption);
    this.update();
    this.loop = () => {
      if (!this.el.isConnected) return;
      if (this.clock.tick()) {
        this.playButton.textContent = 'Play';
        if (!this.ended && this.onEnded) this.onEnded();
        this.ended = true;
      }
      this.update();
      requestAnimationFrame(this.loop);
    };
    requestAnimationFrame(this.loop);
  }

  play() {
    this.clock.play();
    this.playButton.textContent = 'Pause';
  }
  pause() {
    this.clock.pause();
    this.playButton.textContent = 'Play';
  }
  seek(t) {
    this.clock.seek(t);
    this.update();
  }

  update() {
    const t = this.clock.time, t0 = performance.now();
    for (const v of this.views) v.setTime(t);
    this.drawMs += performance.now() - t0;
    this.draws++;
    if (document.activeElement !== this.scrub) this.scrub.value = t;
    this.timeLabel.textContent = `${t.toFixed(2)} / ${this.duration.toFixed(2)} s`;
    renderCaption(this.caption, this.words, t);
  }

  state() {
    return {
      time: this.clock.time,
      playing: this.clock.playing,
      silent: this.clock.silent,
      draw_ms: this.draws ? this.drawMs / this.draws : 0,
      views: this.views.map((v) => ({ label: v.label, joints: v.joints, frame: v.frame, frames: v.frames, webgl: !!v.renderer, antialias: !!v.renderer && !isSoftwareGL(),
                                      segments: v.segments.length, height: v.height })),
    };
  }

  dispose() {
    this.clock.pause();
    for (const v of this.views) v.dispose();
    this.el.remove();
  }
}
