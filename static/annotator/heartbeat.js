// @ts-check
// The heartbeat: renews the rater's lease on the take every minute and reports the seconds of
// active work since the last beat (the page visible and playing, or input in the last 30 s).

const HEARTBEAT_S = 60;
const IDLE_AFTER_MS = 30000;

/**
 * Start counting active seconds and sending heartbeats (nothing for a read-only view).
 * @param {{
 *   api: import("./api.js").Api,
 *   audio: HTMLMediaElement,
 *   assignmentId: number,
 *   readOnly: boolean,
 *   showMessage: import("./messages.js").ShowMessage,
 * }} options
 */
export function startHeartbeat({ api, audio, assignmentId, readOnly, showMessage }) {
  let lastInput = Date.now();
  let activeSeconds = 0;
  for (const type of ["keydown", "pointerdown", "wheel"]) {
    window.addEventListener(type, () => (lastInput = Date.now()), { passive: true, capture: true });
  }
  if (readOnly) return;
  setInterval(() => {
    if (document.visibilityState === "visible" && (!audio.paused || Date.now() - lastInput < IDLE_AFTER_MS)) {
      activeSeconds += 1;
    }
  }, 1000);
  setInterval(async () => {
    const seconds = activeSeconds;
    activeSeconds = 0;
    try {
      await api.heartbeat(assignmentId, seconds);
    } catch (error) {
      const failure = /** @type {import("./api.js").ApiError} */ (error);
      if (!failure.retryable) {
        showMessage(`Your hold on this take ended: ${failure.message}`, "error");
      } else {
        activeSeconds += seconds;
      }
    }
  }, HEARTBEAT_S * 1000);
}
