// @ts-check
// Playback on the audio clock: seeking (optionally playing up to a time), the speed, and the
// stop at the end of a played segment that the animation loop applies.

export class Playback {
  /**
   * @param {{ audio: HTMLMediaElement, duration: number, speedNode: HTMLElement }} options
   */
  constructor({ audio, duration, speedNode }) {
    this.audio = audio;
    this.duration = duration;
    this.speedNode = speedNode;
    /** Where playback started by seek(t, until) stops; null plays on. @type {number | null} */
    this.playUntil = null;
    this.setSpeed(1);
  }

  /**
   * Move the playhead to t (clamped to the take); with `until`, play from there up to it.
   * @param {number} t
   * @param {number | null} [until]
   */
  seek(t, until = null) {
    this.audio.currentTime = Math.min(this.duration, Math.max(0, t));
    if (until != null) {
      this.playUntil = until;
      this.audio.play().catch(() => {});
    }
  }

  /** @param {number} rate playback rate, rounded to 0.1 within [0.1, 2] */
  setSpeed(rate) {
    this.audio.playbackRate = Math.min(2, Math.max(0.1, Math.round(rate * 10) / 10));
    this.speedNode.textContent = `${this.audio.playbackRate.toFixed(1)}×`;
  }

  /** Return the time to show now, pausing at playUntil once playback passes it. */
  tick() {
    const audio = this.audio;
    const t = audio.currentTime;
    if (this.playUntil != null && !audio.paused && t >= this.playUntil) {
      const until = this.playUntil;
      audio.pause();
      audio.currentTime = until;
      this.playUntil = null;
      return until;
    }
    return t;
  }
}
