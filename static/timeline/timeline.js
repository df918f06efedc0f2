// @ts-check
// The timeline: time ruler, waveform (wavesurfer.js on the precomputed peaks, with the audio
// element as its media so the file is never decoded), the word tier and the rater's segment
// row, one time cursor over all of them. Click to seek; wheel or +/- to zoom from the whole take
// down to ~2 s; Shift+wheel / the scrollbar to scroll; the view follows playback.
// Segment row: click selects, dragging an edge moves it (never across a neighbour when the
// project forbids overlaps), dragging on empty space draws a new segment.

import WaveSurfer from "wavesurfer.js";

import { h } from "../dom.js";
import { Viewport, firstEndingAfter, formatTime, tickStep } from "./viewport.js";

const EDGE_HIT_PX = 6;
const HEIGHTS = { ruler: 18, wave: 64, words: 30, segments: 44 };

/** @param {number[][]} pairs */
function interleave(pairs) {
  const out = new Float32Array(pairs.length * 2);
  for (let i = 0; i < pairs.length; i += 1) {
    out[2 * i] = pairs[i][0];
    out[2 * i + 1] = pairs[i][1];
  }
  return out;
}

export class Timeline {
  /**
   * @param {{
   *   container: HTMLElement, media: HTMLMediaElement, duration: number, peaks: any, words: any[],
   *   state: import("../annotator/state.js").AnnotationState, labels: import("../annotator/labels.js").Labels,
   *   kind: string, readOnly?: boolean, frameSeconds?: number, needsKeywords?: (segment: any) => boolean,
   *   onSeek?: (t: number) => void, onMessage?: (text: string, level?: "info" | "warn" | "error") => void,
   * }} options
   */
  constructor({
    container,
    media,
    duration,
    peaks,
    words,
    state,
    labels,
    kind,
    readOnly = false,
    frameSeconds = 1 / 30,
    needsKeywords = () => false,
    onSeek,
    onMessage = () => {},
  }) {
    this.container = container;
    this.media = media;
    this.duration = duration;
    this.words = words;
    this.state = state;
    this.labels = labels;
    this.kind = kind;
    this.readOnly = readOnly;
    this.frameSeconds = frameSeconds;
    this.needsKeywords = needsKeywords;
    this.onSeek = onSeek;
    this.onMessage = onMessage;
    this.time = 0;
    this.pendingStart = null;
    this._drag = null;
    this._currentWord = -1;
    this._dirty = true;
    this._manualScrollAt = -Infinity;
    this._build();
    this.viewport = new Viewport({ duration, width: this.body.clientWidth || 1000 });
    this._createWave(peaks);
    this._observer = new ResizeObserver(() => this._resize());
    this._observer.observe(this.body);
    this._resize();
    state.addEventListener("change", () => this.invalidate());
    state.addEventListener("select", () => this.invalidate());
  }

  // --- DOM ---------------------------------------------------------------------------------

  _build() {
    const root = this.container.appendChild(h("div", { className: "tl" }));
    this.root = root;
    const body = root.appendChild(h("div", { className: "tl-body" }));
    this.body = body;
    this.rulerCanvas = body.appendChild(h("canvas", { className: "tl-ruler" }));
    this.waveBox = body.appendChild(h("div", { className: "tl-wave" }));
    this.wordsCanvas = body.appendChild(h("canvas", { className: "tl-words" }));
    this.segCanvas = body.appendChild(h("canvas", { className: "tl-segments" }));
    this.segCanvas.setAttribute("aria-label", "segments");
    /** @type {[HTMLCanvasElement, number][]} */
    const canvases = [
      [this.rulerCanvas, HEIGHTS.ruler],
      [this.wordsCanvas, HEIGHTS.words],
      [this.segCanvas, HEIGHTS.segments],
    ];
    for (const [canvas, height] of canvases) {
      canvas.style.height = `${height}px`;
    }
    this.waveBox.style.height = `${HEIGHTS.wave}px`;
    /** @type {[string, number][]} */
    const tiers = [
      ["audio", HEIGHTS.ruler],
      ["words", HEIGHTS.ruler + HEIGHTS.wave],
      [this.kind === "emotion" ? "emotion" : "gestures", HEIGHTS.ruler + HEIGHTS.wave + HEIGHTS.words],
    ];
    for (const [label, top] of tiers) {
      const tag = body.appendChild(h("span", { className: "tl-tier-label" }));
      tag.textContent = label;
      tag.style.top = `${top + 1}px`;
    }
    this.cursor = body.appendChild(h("div", { className: "tl-cursor" }));
    this.scrollbar = root.appendChild(h("div", { className: "tl-scroll" }));
    this.scrollInner = this.scrollbar.appendChild(h("div", { className: "tl-scroll-inner" }));

    this.scrollbar.addEventListener("scroll", () => {
      if (this._settingScroll) return;
      this._manualScrollAt = performance.now();
      this.viewport.scrollTo(this.scrollbar.scrollLeft);
      this._syncWave(false);
      this.invalidate();
    });
    body.addEventListener("wheel", (e) => this._onWheel(e), { passive: false });
    body.addEventListener("pointerdown", (e) => this._onPointerDown(e));
    this.segCanvas.addEventListener("pointermove", (e) => this._onHover(e));
    // Keep the keyboard on the page, not on the timeline's elements.
    body.addEventListener("mousedown", (e) => e.preventDefault());
  }

  /** @param {any} peaks */
  _createWave(peaks) {
    this.peakCount = peaks?.peaks?.length ?? 0;
    const data = this.peakCount ? interleave(peaks.peaks) : new Float32Array([0, 0]);
    this.wave = WaveSurfer.create({
      container: this.waveBox,
      media: this.media,
      peaks: [data],
      duration: this.duration,
      height: HEIGHTS.wave,
      waveColor: "#9aa4b8",
      progressColor: "#5b6b8c",
      cursorWidth: 0,
      interact: false,
      autoScroll: false,
      autoCenter: false,
      hideScrollbar: true,
      normalize: true,
      fillParent: true,
      minPxPerSec: 0,
    });
    this.waveReady = new Promise((resolve) => this.wave.once("ready", resolve));
    this.waveReady.then(() => this._syncWave(true));
  }

  _resize() {
    const w = Math.max(1, Math.floor(this.body.clientWidth));
    const dpr = Math.min(2, window.devicePixelRatio || 1);
    this.dpr = dpr;
    for (const canvas of [this.rulerCanvas, this.wordsCanvas, this.segCanvas]) {
      const h = parseInt(canvas.style.height, 10);
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
      canvas.style.width = `${w}px`;
    }
    this.viewport.setWidth(w);
    this._syncWave(true);
    this.invalidate();
  }

  /** @param {boolean} zoomChanged */
  _syncWave(zoomChanged) {
    const vp = this.viewport;
    this.scrollInner.style.width = `${vp.totalWidth}px`;
    this._settingScroll = true;
    this.scrollbar.scrollLeft = vp.scroll;
    this._settingScroll = false;
    this.scrollbar.classList.toggle("hidden", vp.fitted);
    if (!this.wave.getDecodedData()) return;
    if (zoomChanged) this.wave.zoom(vp.fitted ? 0 : vp.pps);
    this.wave.setScroll(vp.scroll);
  }

  // --- view --------------------------------------------------------------------------------

  invalidate() {
    this._dirty = true;
  }

  /** Zoom in (+1) or out (−1) around the cursor (or an x position). */
  /**
   * @param {number} direction
   * @param {number | null} [anchorX]
   */
  zoom(direction, anchorX = null) {
    const vp = this.viewport;
    const x = anchorX ?? Math.min(vp.width, Math.max(0, vp.x(this.time)));
    if (vp.zoomBy(direction > 0 ? 1.5 : 1 / 1.5, x)) {
      this._syncWave(true);
      this.invalidate();
    }
  }

  zoomFit() {
    this.viewport.fit();
    this._syncWave(true);
    this.invalidate();
  }

  /** Called every animation frame with the clock's time. */
  /**
   * @param {number} t
   * @param {boolean} playing
   */
  setTime(t, playing) {
    const moved = t !== this.time;
    this.time = t;
    const vp = this.viewport;
    const userScrolling = performance.now() - this._manualScrollAt < 2500;
    if (moved && !(playing && userScrolling) && vp.follow(t, playing)) {
      this._syncWave(false);
      this._dirty = true;
    }
    const x = vp.x(t);
    if (x < -1 || x > vp.width + 1) {
      this.cursor.style.display = "none";
    } else {
      this.cursor.style.display = "";
      this.cursor.style.transform = `translateX(${Math.round(x)}px)`;
    }
    const word = this._wordAt(t);
    if (word !== this._currentWord) {
      this._currentWord = word;
      this._dirty = true;
    }
    if (this.pendingStart != null && moved) this._dirty = true;
    if (this._dirty) this.draw();
  }

  /** @param {number | null} t */
  setPending(t) {
    this.pendingStart = t;
    this.invalidate();
  }

  /** @param {number} t */
  _wordAt(t) {
    const i = firstEndingAfter(this.words, t);
    const w = this.words[i];
    return w && w.start <= t && t <= w.end ? i : -1;
  }

  // --- drawing -----------------------------------------------------------------------------

  draw() {
    this._dirty = false;
    this._drawRuler();
    this._drawWords();
    this._drawSegments();
  }

  /** @param {HTMLCanvasElement} canvas */
  _ctx(canvas) {
    const ctx = canvas.getContext("2d");
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    return ctx;
  }

  _drawRuler() {
    const ctx = this._ctx(this.rulerCanvas);
    const vp = this.viewport;
    const step = tickStep(vp.pps);
    const h = HEIGHTS.ruler;
    ctx.fillStyle = "#f2f4f7";
    ctx.fillRect(0, 0, vp.width, h);
    ctx.strokeStyle = "#98a2b3";
    ctx.fillStyle = "#475467";
    ctx.font = "10px system-ui, sans-serif";
    ctx.textBaseline = "middle";
    ctx.beginPath();
    const minor = step / 5;
    for (let t = Math.floor(vp.start / minor) * minor; t <= vp.end + minor; t += minor) {
      const x = Math.round(vp.x(t)) + 0.5;
      const major = Math.abs(t / step - Math.round(t / step)) < 1e-6;
      ctx.moveTo(x, major ? h * 0.35 : h * 0.7);
      ctx.lineTo(x, h);
      if (major) ctx.fillText(formatTime(t, step < 1 ? 1 : 0), x + 3, h * 0.35);
    }
    ctx.stroke();
  }

  _drawWords() {
    const ctx = this._ctx(this.wordsCanvas);
    const vp = this.viewport;
    const h = HEIGHTS.words;
    const selected = this.state.selected;
    const keywords = new Set(selected?.keywords ?? []);
    ctx.font = "12px system-ui, sans-serif";
    ctx.textBaseline = "middle";
    if (selected) {
      ctx.fillStyle = "rgba(36, 99, 235, 0.07)";
      const x0 = vp.x(selected.start);
      ctx.fillRect(x0, 0, vp.x(selected.end) - x0, h);
    }
    for (let i = firstEndingAfter(this.words, vp.start); i < this.words.length; i += 1) {
      const w = this.words[i];
      if (w.start > vp.end) break;
      const x0 = Math.round(vp.x(w.start)) + 0.5;
      const x1 = Math.round(vp.x(w.end)) - 0.5;
      const width = Math.max(1, x1 - x0);
      const current = i === this._currentWord;
      const keyword = keywords.has(w.index);
      ctx.fillStyle = current ? "#fde68a" : keyword ? "#dbe7ff" : "#ffffff";
      ctx.fillRect(x0, 3, width, h - 6);
      ctx.strokeStyle = keyword ? "#2463eb" : current ? "#b54708" : "#c2c8d3";
      ctx.lineWidth = keyword || current ? 1.5 : 1;
      ctx.strokeRect(x0, 3, width, h - 6);
      if (width > 14) {
        ctx.save();
        ctx.beginPath();
        ctx.rect(x0 + 2, 0, width - 4, h);
        ctx.clip();
        ctx.fillStyle = "#1d2330";
        ctx.font = keyword ? "600 12px system-ui, sans-serif" : "12px system-ui, sans-serif";
        ctx.fillText(w.text, x0 + 3, h / 2);
        ctx.restore();
      }
    }
  }

  /** @param {import("../annotator/state.js").Segment} s */
  _segmentLabel(s) {
    if (this.kind === "emotion") return this.labels.emotionName(s.emotion);
    let text = s.level == null ? "?" : this.labels.levelName(s.level);
    if (s.related === true) text += " · related";
    else if (s.related === false) text += " · unrelated";
    if (s.flag) text += ` · ${s.flag}`;
    return text;
  }

  /** @param {import("../annotator/state.js").Segment} s */
  _segmentColour(s) {
    return this.kind === "emotion" ? this.labels.emotionColour(s.emotion) : this.labels.levelColour(s.level);
  }

  _drawSegments() {
    const ctx = this._ctx(this.segCanvas);
    const vp = this.viewport;
    const h = HEIGHTS.segments;
    ctx.fillStyle = "#fbfcfd";
    ctx.fillRect(0, 0, vp.width, h);
    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "middle";
    const selectedId = this.state.selectedId;
    const drawOne = (/** @type {import("../annotator/state.js").Segment} */ s, /** @type {boolean} */ selected) => {
      let { start, end } = s;
      if (this._drag?.mode === "edge" && this._drag.id === s.id) {
        if (this._drag.edge === "start") start = this._drag.value;
        else end = this._drag.value;
      }
      const x0 = vp.x(start);
      const x1 = vp.x(end);
      if (x1 < -2 || x0 > vp.width + 2) return;
      const width = Math.max(2, x1 - x0);
      ctx.globalAlpha = 0.85;
      ctx.fillStyle = this._segmentColour(s);
      ctx.fillRect(x0, 6, width, h - 12);
      ctx.globalAlpha = 1;
      ctx.lineWidth = selected ? 2 : 1;
      ctx.strokeStyle = selected ? "#101828" : "rgba(16,24,40,0.45)";
      ctx.strokeRect(x0 + 0.5, 6.5, width - 1, h - 13);
      if (selected) {
        const ex = this.state.selectedEdge === "start" ? x0 : x1;
        ctx.fillStyle = "#ffffff";
        ctx.fillRect(ex - 3, 1, 6, h - 2);
        ctx.fillStyle = "#101828";
        ctx.fillRect(ex - 2, 2, 4, h - 4);
      }
      const warn = this.needsKeywords(s);
      if (width > 16) {
        ctx.save();
        ctx.beginPath();
        ctx.rect(x0 + 2, 0, width - 4, h);
        ctx.clip();
        ctx.fillStyle = "#101828";
        ctx.fillText((warn ? "⚠ " : "") + this._segmentLabel(s), x0 + 5, h / 2);
        ctx.restore();
      } else if (warn) {
        ctx.fillStyle = "#b54708";
        ctx.fillText("⚠", x0, 4);
      }
    };
    let selected = null;
    for (const s of this.state.sorted()) {
      if (s.end < vp.start) continue;
      if (s.start > vp.end) break;
      if (s.id === selectedId) selected = s;
      else drawOne(s, false);
    }
    if (selected) drawOne(selected, true);
    // A segment being drawn with the mouse, or the marked start while recording.
    let ghost = null;
    if (this._drag?.mode === "create" && this._drag.range) ghost = this._drag.range;
    else if (this.pendingStart != null) {
      ghost = [Math.min(this.pendingStart, this.time), Math.max(this.pendingStart, this.time)];
    }
    if (ghost) {
      const x0 = vp.x(ghost[0]);
      const x1 = vp.x(ghost[1]);
      ctx.fillStyle = "rgba(227, 27, 84, 0.15)";
      ctx.fillRect(x0, 4, Math.max(1, x1 - x0), h - 8);
      ctx.strokeStyle = "#e31b54";
      ctx.setLineDash([4, 3]);
      ctx.strokeRect(x0 + 0.5, 4.5, Math.max(1, x1 - x0) - 1, h - 9);
      ctx.setLineDash([]);
      if (this.pendingStart != null) {
        const px = Math.round(vp.x(this.pendingStart)) + 0.5;
        ctx.fillStyle = "#e31b54";
        ctx.fillRect(px - 1, 0, 2, h);
      }
    }
  }

  // --- mouse -------------------------------------------------------------------------------

  /** @param {MouseEvent} e */
  _localX(e) {
    return e.clientX - this.body.getBoundingClientRect().left;
  }

  /**
   * The segment edge (or, failing that, body) under x px.
   * @param {number} x
   * @returns {{ segment: import("../annotator/state.js").Segment, edge: import("../annotator/state.js").Edge | null } | null}
   */
  _hit(x) {
    const vp = this.viewport;
    const list = this.state.sorted();
    const sel = this.state.selected;
    const candidates = sel ? [sel, ...list] : list;
    for (const s of candidates) {
      for (const edge of /** @type {const} */ (["start", "end"])) {
        if (Math.abs(vp.x(s[edge]) - x) <= EDGE_HIT_PX) return { segment: s, edge };
      }
    }
    const t = vp.time(x);
    const body = [...list].reverse().find((s) => s.start <= t && t <= s.end);
    return body ? { segment: body, edge: null } : null;
  }

  /** @param {MouseEvent} e */
  _onHover(e) {
    if (this._drag) return;
    const hit = this._hit(this._localX(e));
    this.segCanvas.style.cursor =
      hit?.edge && !this.readOnly ? "ew-resize" : hit ? "pointer" : this.readOnly ? "default" : "crosshair";
  }

  /** @param {WheelEvent} e */
  _onWheel(e) {
    e.preventDefault();
    const vp = this.viewport;
    const horizontal = e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY);
    if (horizontal) {
      const delta = Math.abs(e.deltaX) > Math.abs(e.deltaY) ? e.deltaX : e.deltaY;
      this._manualScrollAt = performance.now();
      vp.scrollTo(vp.scroll + delta);
      this._syncWave(false);
    } else {
      const factor = Math.exp(-e.deltaY * 0.0025);
      if (vp.zoomBy(factor, this._localX(e))) this._syncWave(true);
    }
    this.invalidate();
  }

  /** @param {PointerEvent} e */
  _onPointerDown(e) {
    if (e.button !== 0) return;
    const x = this._localX(e);
    const t = this.viewport.time(x);
    const onSegments = e.target === this.segCanvas;
    if (!onSegments) {
      this.onSeek(t);
      return;
    }
    const hit = this._hit(x);
    if (hit) this.state.select(hit.segment.id, hit.edge ?? undefined);
    if (this.readOnly) {
      if (!hit) this.onSeek(t);
      return;
    }
    if (hit?.edge) {
      const limits = this.state.edgeLimits(hit.segment.id, hit.edge);
      this._drag = { mode: "edge", id: hit.segment.id, edge: hit.edge, limits, value: hit.segment[hit.edge] };
    } else if (!hit) {
      this._drag = { mode: "create", t0: t, range: null, x0: x };
    } else {
      return;
    }
    this.segCanvas.setPointerCapture(e.pointerId);
    const move = (/** @type {PointerEvent} */ ev) => this._onDragMove(ev);
    const up = () => {
      this.segCanvas.removeEventListener("pointermove", move);
      this.segCanvas.removeEventListener("pointerup", up);
      this.segCanvas.removeEventListener("pointercancel", up);
      this._onDragEnd();
    };
    this.segCanvas.addEventListener("pointermove", move);
    this.segCanvas.addEventListener("pointerup", up);
    this.segCanvas.addEventListener("pointercancel", up);
  }

  /** @param {PointerEvent} e */
  _onDragMove(e) {
    const d = this._drag;
    if (!d) return;
    const t = this.viewport.time(this._localX(e));
    if (d.mode === "edge") {
      d.value = Math.min(d.limits[1], Math.max(d.limits[0], t));
    } else {
      d.range = Math.abs(this._localX(e) - d.x0) >= 4 ? this.state.fitRange(d.t0, t) : null;
    }
    this.invalidate();
    this.draw();
  }

  _onDragEnd() {
    const d = this._drag;
    this._drag = null;
    if (!d) return;
    try {
      if (d.mode === "edge") {
        this.state.update(d.id, { [d.edge]: d.value }, { label: `move ${d.edge}` });
      } else if (d.range && d.range[1] - d.range[0] >= this.frameSeconds) {
        this.state.create({ start: d.range[0], end: d.range[1] });
      } else {
        this.state.select(null);
        this.onSeek(d.t0);
      }
    } catch (error) {
      this.onMessage(error.message, "error");
    }
    this.invalidate();
  }

  dispose() {
    this._observer.disconnect();
    this.wave.destroy();
  }
}
