// @ts-check
// A participant's trial page (and the staff preview): the clip in the skeleton player (or a
// video) on the audio clock, played from the start only; when it has played to the end the
// page tells the server (POST played_url with the seconds actually played, from the audio
// element's played ranges) and only then unlocks the rating buttons. The server refuses
// ratings of a clip without that event, so this is a convenience, not the enforcement.
// For tests and debugging the state lives on window.gesturelabTrial.

import { createClock, mediaSource, whenReady } from "../player/media.js";
import { loadSkeletonPlayer, VideoPlayer } from "../player/player.js";

const RETRIES = 4;

/** @param {HTMLMediaElement} media */
function playedSeconds(media) {
  let total = 0;
  for (let i = 0; i < media.played.length; i += 1) {
    total += media.played.end(i) - media.played.start(i);
  }
  return total;
}

/** @param {number} ms */
function sleep(ms) {
  return new Promise((resolve) => setTimeout(resolve, ms));
}

/**
 * @param {{ played_url: string, csrf_token: string }} config
 * @param {number} seconds
 */
async function reportPlayed(config, seconds) {
  const body = new URLSearchParams({ play_seconds: seconds.toFixed(3) });
  for (let attempt = 0; ; attempt += 1) {
    try {
      const response = await fetch(config.played_url, {
        method: "POST",
        credentials: "same-origin",
        headers: { "X-CSRFToken": config.csrf_token, Accept: "application/json" },
        body,
      });
      if (response.ok) return { ok: true };
      // 503: the server's database was busy and recorded nothing; ask again after a while.
      if (response.status === 503 && attempt < RETRIES) {
        const asked = Number.parseInt(response.headers.get("Retry-After") ?? "", 10);
        await sleep(Number.isFinite(asked) ? asked * 1000 : 500 * 2 ** attempt);
        continue;
      }
      const answer = await response.json().catch(() => ({}));
      return { ok: false, message: answer.error?.message || `HTTP ${response.status}` };
    } catch {
      if (attempt >= RETRIES) return { ok: false, message: "no connection; please play it again" };
      await sleep(500 * 2 ** attempt);
    }
  }
}

async function main() {
  const config = JSON.parse(document.getElementById("trial-config").textContent);
  const root = document.getElementById("trial");
  const stage = document.getElementById("stage");
  const play = /** @type {HTMLButtonElement} */ (document.getElementById("play"));
  const status = document.getElementById("play-status");
  const ratings = /** @type {HTMLFieldSetElement | null} */ (document.getElementById("ratings"));
  /** @type {{ config: any, played: boolean, reports: number, [key: string]: any }} */
  const state = { config, played: Boolean(config.played), reports: 0 };
  /** @type {any} */ (window).gesturelabTrial = state;

  const unlock = () => {
    state.played = true;
    if (ratings) ratings.disabled = false;
    root.dataset.state = "played";
    status.textContent = config.preview ? "" : "Now answer the questions below.";
  };

  const source = await mediaSource(config.audio);
  const clock = createClock({ src: source.src, container: root });
  clock.muted = Boolean(config.muted);
  state.audio = clock;
  await whenReady(clock);
  const player = config.video
    ? new VideoPlayer({ container: stage, clock, src: config.video })
    : await loadSkeletonPlayer({
        container: stage,
        clock,
        skeletonUrl: config.skeleton,
        motionUrl: config.motion,
      });
  state.player = player;
  const loop = () => {
    player.tick();
    requestAnimationFrame(loop);
  };
  requestAnimationFrame(loop);

  play.disabled = false;
  root.dataset.state = state.played ? "played" : "ready";
  status.textContent = state.played ? "Now answer the questions below." : "Press play to watch the clip.";
  if (state.played) unlock();

  play.addEventListener("click", async () => {
    clock.currentTime = 0;
    play.disabled = true;
    root.dataset.state = state.played ? "played" : "playing";
    status.textContent = "Playing …";
    try {
      await clock.play();
    } catch (error) {
      play.disabled = false;
      status.textContent = `The clip cannot play: ${error.message}`;
    }
  });

  clock.addEventListener("ended", async () => {
    play.disabled = false;
    play.textContent = "Play again";
    if (state.played || config.preview) {
      unlock();
      return;
    }
    status.textContent = "Saving …";
    const result = await reportPlayed(config, playedSeconds(clock));
    state.reports += 1;
    if (result.ok) {
      unlock();
    } else {
      root.dataset.state = "ready";
      status.textContent = `Please play the clip again (${result.message}).`;
    }
  });
}

main().catch((error) => {
  const status = document.getElementById("play-status");
  if (status) status.textContent = `The clip could not be loaded: ${error.message}`;
  const root = document.getElementById("trial");
  if (root) root.dataset.state = "error";
});
