// @ts-check
// The animation loop: the audio clock drives the player, the timeline and the time display.

import { formatTime } from "../timeline/viewport.js";

/**
 * Start the loop and return its statistics (how long each loop body takes; tests check it stays
 * far below a 60 Hz frame).
 * @param {{
 *   audio: HTMLMediaElement,
 *   playback: import("./playback.js").Playback,
 *   player: { tick(t: number): number },
 *   timeline: import("../timeline/timeline.js").Timeline,
 *   timeNode: HTMLElement,
 *   frameNode: HTMLElement,
 *   duration: number,
 * }} options
 */
export function startLoop({ audio, playback, player, timeline, timeNode, frameNode, duration }) {
  let shownTime = -1;
  let shownFrame = -1;
  const loopStats = { frames: 0, totalMs: 0, maxMs: 0 };
  function loop() {
    const started = performance.now();
    const t = playback.tick();
    const frame = player.tick(t);
    timeline.setTime(t, !audio.paused);
    if (t !== shownTime) {
      shownTime = t;
      timeNode.textContent = `${formatTime(t)} / ${formatTime(duration)}`;
    }
    if (frame !== shownFrame) {
      shownFrame = frame;
      frameNode.textContent = `frame ${frame}`;
    }
    const spent = performance.now() - started;
    loopStats.frames += 1;
    loopStats.totalMs += spent;
    if (spent > loopStats.maxMs) loopStats.maxMs = spent;
    requestAnimationFrame(loop);
  }
  requestAnimationFrame(loop);
  return loopStats;
}
