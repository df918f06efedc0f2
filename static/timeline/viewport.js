// @ts-check
// The timeline's window on the take: pixels per second and a horizontal scroll (integer px).
// Zoom runs from the whole take in the width down to `minVisible` seconds (about 2 s).
// Pure module: tested with node --test.

export class Viewport {
  /** @param {{ duration: number, width?: number, minVisible?: number }} options */
  constructor({ duration, width = 1000, minVisible = 2 }) {
    this.duration = Math.max(duration, 0.001);
    this.minVisible = minVisible;
    this.width = Math.max(1, width);
    this.pps = this.minPps;
    this.scroll = 0;
  }

  get minPps() {
    return this.width / this.duration;
  }

  get maxPps() {
    return Math.max(this.minPps, this.width / this.minVisible);
  }

  get totalWidth() {
    return Math.ceil(this.duration * this.pps);
  }

  get maxScroll() {
    return Math.max(0, this.totalWidth - this.width);
  }

  get start() {
    return this.scroll / this.pps;
  }

  get end() {
    return Math.min(this.duration, (this.scroll + this.width) / this.pps);
  }

  get visibleSeconds() {
    return this.width / this.pps;
  }

  /** True when the whole take is in view (the waveform then fills its parent). */
  get fitted() {
    return this.pps <= this.minPps * 1.0001;
  }

  /** @param {number} t */
  x(t) {
    return t * this.pps - this.scroll;
  }

  /** @param {number} x */
  time(x) {
    return Math.min(this.duration, Math.max(0, (x + this.scroll) / this.pps));
  }

  /** @param {number} width */
  setWidth(width) {
    const anchor = this.start;
    const wasFitted = this.fitted;
    this.width = Math.max(1, width);
    this.pps = wasFitted ? this.minPps : Math.min(this.maxPps, Math.max(this.minPps, this.pps));
    this.scrollTo(anchor * this.pps);
  }

  /** @param {number} px */
  scrollTo(px) {
    this.scroll = Math.round(Math.min(this.maxScroll, Math.max(0, px)));
    return this.scroll;
  }

  /**
   * Zoom by `factor` keeping the time under `anchorX` (px from the left) in place.
   * @param {number} factor
   * @param {number} [anchorX]
   */
  zoomBy(factor, anchorX = this.width / 2) {
    const t = (anchorX + this.scroll) / this.pps;
    const pps = Math.min(this.maxPps, Math.max(this.minPps, this.pps * factor));
    if (Math.abs(pps - this.pps) < 1e-9) return false;
    this.pps = pps;
    this.scrollTo(t * pps - anchorX);
    return true;
  }

  fit() {
    this.pps = this.minPps;
    this.scroll = 0;
  }

  /**
   * Keep time t in view. While playing, page forward when t passes 90 % of the width (t goes
   * to 10 %); otherwise centre t when it is out of view. Returns true when the view moved.
   * @param {number} t
   * @param {boolean} playing
   */
  follow(t, playing) {
    const x = this.x(t);
    const before = this.scroll;
    if (playing) {
      if (x > this.width * 0.9 || x < 0) this.scrollTo(t * this.pps - this.width * 0.1);
    } else if (x < 0 || x > this.width) {
      this.scrollTo(t * this.pps - this.width / 2);
    }
    return this.scroll !== before;
  }
}

/**
 * Index of the first item whose end ≥ t in a list sorted by start with non-overlapping items.
 * @param {{ end: number }[]} items
 * @param {number} t
 */
export function firstEndingAfter(items, t) {
  let lo = 0;
  let hi = items.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (items[mid].end < t) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

/**
 * A "nice" tick step (s) so that labels are at least `minPx` apart at `pps`.
 * @param {number} pps
 * @param {number} [minPx]
 */
export function tickStep(pps, minPx = 70) {
  const steps = [0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 30, 60, 120, 300, 600];
  return steps.find((s) => s * pps >= minPx) ?? 600;
}

/**
 * Return t seconds as m:ss.sss (`digits` decimals).
 * @param {number} t
 * @param {number} [digits]
 */
export function formatTime(t, digits = 3) {
  const sign = t < 0 ? "-" : "";
  const a = Math.abs(t);
  const m = Math.floor(a / 60);
  const s = a - m * 60;
  const sec = s.toFixed(digits).padStart(digits ? digits + 3 : 2, "0");
  return `${sign}${m}:${sec}`;
}
