// The skeleton player of the report and study pages: BVH text -> three.js skeleton (its
// BVHLoader), drawn as bones in a WebGL view (or, where the browser has no WebGL, projected onto
// a 2D canvas), and a shared playback clock that follows the clip's audio so that every view,
// the caption track and the scrub bar show the same instant.
import * as THREE from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';

// Joints of a BVH file as BVHLoader builds them: ROOT, JOINT and End Site nodes.
export function countBvhJoints(text) {
  return (text.match(/^\s*(ROOT|JOINT|End Site)\b/gm) || []).length;
}

function webglRenderer(canvas) {
  try {
    return new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    return null;
  }
}

// One skeleton in its own canvas. `label` is shown under it.
export class SkeletonView {
  constructor(parent, label, bvhText, color = 0x2060c0) {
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

    this.root = this.skeleton.bones[0];
    this.group = new THREE.Group();
    this.group.add(this.root);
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

    this.renderer = webglRenderer(this.canvas);
    this.color = color;
    this.fit();
    if (this.renderer) {
      this.scene = new THREE.Scene();
      this.scene.background = new THREE.Color(0xf4f4f0);
      this.scene.add(this.group);
      const helper = new THREE.SkeletonHelper(this.root);
      helper.material = new THREE.LineBasicMaterial({ color, linewidth: 2 });
      this.scene.add(helper);
      this.grid = new THREE.GridHelper(400, 8, 0xbbbbbb, 0xdddddd);
      this.scene.add(this.grid);
      this.camera = new THREE.PerspectiveCamera(35, this.canvas.width / this.canvas.height, 1, 5000);
    } else {
      this.ctx = this.canvas.getContext('2d');
    }
    this.frameCamera(this.box);
  }

  // Points the camera at `box` (views compared side by side share one, so that sizes compare).
  frameCamera(box) {
    this.view = box.clone();
    if (this.renderer) {
      const c = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3());
      const dist = 1.25 * Math.max(size.y, size.x) / (2 * Math.tan((35 * Math.PI) / 360));
      this.camera.position.set(c.x + 0.35 * dist, c.y + 0.1 * size.y, c.z + dist);
      this.camera.lookAt(c);
      this.grid.position.set(c.x, box.min.y, c.z);
    }
    this.setTime(0);
  }

  // The bounding box of the joints over the clip (sampled), so the camera never loses them.
  fit() {
    this.box = new THREE.Box3();
    const p = new THREE.Vector3();
    for (let k = 0; k <= 10; k++) {
      this.mixer.setTime((this.duration * k) / 10);
      this.group.updateMatrixWorld(true);
      for (const b of this.skeleton.bones) this.box.expandByPoint(p.setFromMatrixPosition(b.matrixWorld));
    }
    if (this.box.isEmpty()) this.box.set(new THREE.Vector3(-50, 0, -50), new THREE.Vector3(50, 180, 50));
  }

  setTime(t) {
    const tt = Math.min(Math.max(t, 0), this.duration);
    this.mixer.setTime(tt);
    this.frame = Math.min(this.frames - 1, Math.round(tt / this.frameTime));
    this.group.updateMatrixWorld(true);
    this.render();
  }

  render() {
    if (this.renderer) {
      this.renderer.render(this.scene, this.camera);
      return;
    }
    // Front view, orthographic: x right, y up.
    const ctx = this.ctx, w = this.canvas.width, h = this.canvas.height;
    ctx.fillStyle = '#f4f4f0';
    ctx.fillRect(0, 0, w, h);
    const size = this.view.getSize(new THREE.Vector3()), c = this.view.getCenter(new THREE.Vector3());
    const s = 0.85 * Math.min(w / Math.max(size.x, 1), h / Math.max(size.y, 1));
    const p = new THREE.Vector3(), q = new THREE.Vector3();
    ctx.strokeStyle = '#' + this.color.toString(16).padStart(6, '0');
    ctx.lineWidth = 2;
    ctx.beginPath();
    for (const b of this.skeleton.bones) {
      if (!b.parent || !b.parent.isBone) continue;
      p.setFromMatrixPosition(b.matrixWorld);
      q.setFromMatrixPosition(b.parent.matrixWorld);
      ctx.moveTo(w / 2 + s * (q.x - c.x), h / 2 - s * (q.y - c.y));
      ctx.lineTo(w / 2 + s * (p.x - c.x), h / 2 - s * (p.y - c.y));
    }
    ctx.stroke();
  }

  get joints() {
    return this.skeleton.bones.length;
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
  // systems: [{label, bvh}]; colors: one per view (default: a palette); the views share one
  // camera framing.
  constructor(parent, { systems, audioSrc, words, showControls = true, onEnded = null, colors = null }) {
    this.el = document.createElement('div');
    this.el.className = 'stage';
    const views = document.createElement('div');
    views.className = 'views';
    this.el.append(views);
    parent.append(this.el);
    const palette = colors || [0x606060, 0x2060c0, 0xc04020, 0x209040, 0x8040b0, 0xb08020];
    this.views = systems.map((s, i) => new SkeletonView(views, s.label, s.bvh, palette[i % palette.length]));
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
    const t = this.clock.time;
    for (const v of this.views) v.setTime(t);
    if (document.activeElement !== this.scrub) this.scrub.value = t;
    this.timeLabel.textContent = `${t.toFixed(2)} / ${this.duration.toFixed(2)} s`;
    renderCaption(this.caption, this.words, t);
  }

  state() {
    return {
      time: this.clock.time,
      playing: this.clock.playing,
      silent: this.clock.silent,
      views: this.views.map((v) => ({ label: v.label, joints: v.joints, frame: v.frame, frames: v.frames, webgl: !!v.renderer })),
    };
  }

  dispose() {
    this.clock.pause();
    for (const v of this.views) if (v.renderer) v.renderer.dispose();
    this.el.remove();
  }
}
