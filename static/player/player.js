// @ts-check
// The motion view, driven by the AUDIO CLOCK: every animation frame reads clock.currentTime
// and shows playback frame round(t · fps), so pose and sound stay within one frame.
//
// SkeletonPlayer draws the take's playback motion (float32 LE, frames × joints × 3, BVH units,
// Y up) with three.js: one LineSegments for the bones and one InstancedMesh of small spheres
// for the joints. Both buffers are written in place per frame (no allocation), and the scene
// renders only when the frame or the camera changed, so a 10-minute take (18,000 frames ×
// 75 joints ≈ 16 MB) plays as cheaply as a short one.
// VideoPlayer shows an uploaded video instead, slaved to the same clock.

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

/**
 * @param {number} t
 * @param {number} fps
 * @param {number} count
 */
function clampFrame(t, fps, count) {
  if (!(count > 0)) return 0;
  const f = Math.round((Number.isFinite(t) ? t : 0) * fps);
  return Math.min(count - 1, Math.max(0, f));
}

export class SkeletonPlayer {
  /**
   * @param {object} o
   * @param {HTMLElement} o.container where the canvas goes
   * @param {HTMLMediaElement} o.clock the audio element whose currentTime is the clock
   * @param {any} o.skeleton playback_skeleton JSON
   * @param {Float32Array} o.positions frames × joints × 3
   */
  constructor({ container, clock, skeleton, positions }) {
    this.container = container;
    this.clock = clock;
    this.skeleton = skeleton;
    this.fps = skeleton.fps || 30;
    this.jointCount = skeleton.joint_names?.length ?? skeleton.parents.length;
    const stride = this.jointCount * 3;
    this.frameCount = Math.min(skeleton.frame_count ?? Infinity, Math.floor(positions.length / stride));
    this.positions = positions;
    this.bones = skeleton.bones?.length
      ? skeleton.bones
      : skeleton.parents
          .map((/** @type {number} */ p, /** @type {number} */ c) => [p, c])
          .filter((/** @type {number[]} */ [p]) => p >= 0);
    this.currentFrame = -1;
    this.renders = 0;
    this._dirty = true;
    this.webgl = false;
    this._build();
  }

  _build() {
    const canvas = document.createElement("canvas");
    canvas.className = "player-canvas";
    this.container.append(canvas);
    this.canvas = canvas;
    try {
      this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, alpha: false });
      this.webgl = true;
    } catch (error) {
      this.renderer = null;
      const note = document.createElement("p");
      note.className = "player-error";
      note.textContent = `3D view unavailable (WebGL: ${error.message}). Audio and timeline still work.`;
      this.container.append(note);
      return;
    }
    this.renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
    this.renderer.setClearColor(0xf4f6f9);

    const scene = new THREE.Scene();
    this.scene = scene;
    const { min, max } = this.skeleton.bounds ?? { min: [-50, 0, -50], max: [50, 180, 50] };
    this.center = new THREE.Vector3((min[0] + max[0]) / 2, (min[1] + max[1]) / 2, (min[2] + max[2]) / 2);
    const size = new THREE.Vector3(max[0] - min[0], max[1] - min[1], max[2] - min[2]);
    this.size = size;
    const radius = Math.max(size.x, size.y, size.z, 1);
    this.radius = radius;

    // Bones: two vertices per bone, rewritten in place every frame.
    const bonePositions = new Float32Array(this.bones.length * 6);
    const geometry = new THREE.BufferGeometry();
    this.boneAttr = new THREE.BufferAttribute(bonePositions, 3);
    this.boneAttr.setUsage(THREE.DynamicDrawUsage);
    geometry.setAttribute("position", this.boneAttr);
    const lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color: 0x1d2330 }));
    lines.frustumCulled = false;
    scene.add(lines);

    // Joints: instanced spheres whose matrices' translations are rewritten in place.
    const sphere = new THREE.SphereGeometry(radius * 0.008, 8, 6);
    const joints = new THREE.InstancedMesh(sphere, new THREE.MeshBasicMaterial({ color: 0x2463eb }), this.jointCount);
    joints.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    joints.frustumCulled = false;
    const identity = new THREE.Matrix4();
    for (let j = 0; j < this.jointCount; j += 1) joints.setMatrixAt(j, identity);
    this.joints = joints;
    scene.add(joints);

    // Floor grid at the lowest point, for depth.
    const grid = new THREE.GridHelper(radius * 3, 12, 0xc7ccd6, 0xe1e5eb);
    grid.position.set(this.center.x, min[1], this.center.z);
    scene.add(grid);

    this.camera = new THREE.PerspectiveCamera(35, 1, radius * 0.01, radius * 50);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.enableDamping = false;
    this.controls.addEventListener("change", () => {
      this._dirty = true;
    });
    this.resetView();

    this._resize = () => {
      const w = Math.max(1, this.container.clientWidth);
      const h = Math.max(1, this.container.clientHeight);
      this.renderer.setSize(w, h, false);
      canvas.style.width = `${w}px`;
      canvas.style.height = `${h}px`;
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
      this._frameCamera();
      this._dirty = true;
    };
    this._observer = new ResizeObserver(this._resize);
    this._observer.observe(this.container);
    this._resize();
  }

  /** Front view (the BVH's +Z faces the camera), framing the motion's bounds. */
  resetView() {
    if (!this.camera) return;
    this._viewDirection = new THREE.Vector3(0, 0.08, 1).normalize();
    this._frameCamera(true);
  }

  _frameCamera(reset = false) {
    if (!this.camera) return;
    const fov = THREE.MathUtils.degToRad(this.camera.fov);
    const aspect = this.camera.aspect || 1;
    const halfH = Math.max(this.size.y, 1) / 2;
    const halfW = Math.max(this.size.x, this.size.z, 1) / 2;
    const distV = halfH / Math.tan(fov / 2);
    const distH = halfW / (Math.tan(fov / 2) * aspect);
    const distance = Math.max(distV, distH) * 1.15 + this.size.z / 2;
    if (reset || !this._framed) {
      this.camera.position.copy(this.center).addScaledVector(this._viewDirection, distance);
      this.controls.target.copy(this.center);
      this.controls.update();
      this._framed = true;
    }
    this._dirty = true;
  }

  /** Show the frame at time t (seconds): the clock's time unless given. */
  tick(t = this.clock.currentTime) {
    const frame = clampFrame(t, this.fps, this.frameCount);
    if (frame !== this.currentFrame) {
      this.currentFrame = frame;
      this._writeFrame(frame);
    }
    if (this._dirty && this.renderer) {
      this.renderer.render(this.scene, this.camera);
      this.renders += 1;
      this._dirty = false;
    }
    return frame;
  }

  /** @param {number} frame */
  _writeFrame(frame) {
    if (!this.renderer) return;
    const p = this.positions;
    const base = frame * this.jointCount * 3;
    const bones = this.boneAttr.array;
    for (let b = 0, o = 0; b < this.bones.length; b += 1, o += 6) {
      const pa = base + this.bones[b][0] * 3;
      const pc = base + this.bones[b][1] * 3;
      bones[o] = p[pa];
      bones[o + 1] = p[pa + 1];
      bones[o + 2] = p[pa + 2];
      bones[o + 3] = p[pc];
      bones[o + 4] = p[pc + 1];
      bones[o + 5] = p[pc + 2];
    }
    this.boneAttr.needsUpdate = true;
    const m = this.joints.instanceMatrix.array; // column-major 4×4 per joint: translation 12..14
    for (let j = 0, o = 0; j < this.jointCount; j += 1, o += 16) {
      m[o + 12] = p[base + j * 3];
      m[o + 13] = p[base + j * 3 + 1];
      m[o + 14] = p[base + j * 3 + 2];
    }
    this.joints.instanceMatrix.needsUpdate = true;
    this._dirty = true;
  }

  dispose() {
    this._observer?.disconnect();
    this.controls?.dispose();
    this.renderer?.dispose();
  }
}

/** An uploaded video in place of the skeleton, kept on the audio clock. */
export class VideoPlayer {
  /** @param {{ container: HTMLElement, clock: HTMLMediaElement, src: string, fps?: number }} options */
  constructor({ container, clock, src, fps = 30 }) {
    this.clock = clock;
    this.fps = fps;
    this.currentFrame = -1;
    this.webgl = false;
    const video = document.createElement("video");
    video.className = "player-video";
    video.muted = true; // the sound is the <audio> clock's
    video.playsInline = true;
    video.preload = "auto";
    video.src = src;
    container.append(video);
    this.video = video;
    this.frameCount = Infinity;
  }

  tick(t = this.clock.currentTime) {
    const v = this.video;
    if (v.playbackRate !== this.clock.playbackRate) v.playbackRate = this.clock.playbackRate;
    const playing = !this.clock.paused;
    if (playing && v.paused) v.play().catch(() => {});
    if (!playing && !v.paused) v.pause();
    const drift = Math.abs(v.currentTime - t);
    if ((!playing && drift > 0.5 / this.fps) || drift > 0.1) v.currentTime = t;
    this.currentFrame = clampFrame(t, this.fps, this.frameCount);
    return this.currentFrame;
  }

  resetView() {}

  dispose() {
    this.video.pause();
    this.video.removeAttribute("src");
  }
}

/**
 * Return a SkeletonPlayer for the take's playback skeleton and motion.
 * @param {{ container: HTMLElement, clock: HTMLMediaElement, skeletonUrl: string, motionUrl: string, signal?: AbortSignal }} options
 */
export async function loadSkeletonPlayer({ container, clock, skeletonUrl, motionUrl, signal }) {
  const [skeleton, buffer] = await Promise.all([
    fetch(skeletonUrl, { credentials: "same-origin", signal }).then((r) => {
      if (!r.ok) throw new Error(`skeleton: HTTP ${r.status}`);
      return r.json();
    }),
    fetch(motionUrl, { credentials: "same-origin", signal }).then((r) => {
      if (!r.ok) throw new Error(`motion: HTTP ${r.status}`);
      return r.arrayBuffer();
    }),
  ]);
  const positions = new Float32Array(buffer, 0, Math.floor(buffer.byteLength / 4));
  return new SkeletonPlayer({ container, clock, skeleton, positions });
}
