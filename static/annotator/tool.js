// @ts-check
// The annotation tool's entry point: reads #tool-config, loads GET /api/assignments/{id}, builds
// the player (skeleton or video on the audio clock), the timeline, the side panel, the key map
// and the autosave queue, then starts the loop that reads audio.currentTime. main() only wires
// the modules together; for tests and debugging everything lives on window.gesturelab.

import { h } from "../dom.js";
import { createClock, mediaSource, whenReady } from "../player/media.js";
import { loadSkeletonPlayer, VideoPlayer } from "../player/player.js";
import { Timeline } from "../timeline/timeline.js";
import { createActions } from "./actions.js";
import { Api } from "./api.js";
import { Autosave } from "./autosave.js";
import { installAutosaveUi } from "./conflicts.js";
import { startHeartbeat } from "./heartbeat.js";
import { createHelp } from "./help.js";
import { buildKeymap, installKeys } from "./keys.js";
import { Labels } from "./labels.js";
import { ensureStylesheet, layout } from "./layout.js";
import { startLoop } from "./loop.js";
import { createMessages } from "./messages.js";
import { Panel } from "./panel.js";
import { Playback } from "./playback.js";
import { AnnotationState } from "./state.js";
import { createSubmit } from "./submit.js";

/**
 * Return the take's player: the video or the skeleton on the audio clock, or a stand-in.
 * @param {any} take
 * @param {HTMLMediaElement} audio
 * @param {HTMLElement} container
 */
async function playerLoad(take, audio, container) {
  try {
    if (take.media.video) {
      const video = await mediaSource(take.media.video);
      return new VideoPlayer({ container, clock: audio, src: video.src, fps: 30 });
    }
    return await loadSkeletonPlayer({
      container,
      clock: audio,
      skeletonUrl: take.media.playback_skeleton,
      motionUrl: take.media.playback_motion,
    });
  } catch (error) {
    container.append(
      h("p", { className: "player-error" }, `Motion unavailable: ${/** @type {Error} */ (error).message}`),
    );
    return { currentFrame: 0, fps: 30, frameCount: 0, tick: () => 0, resetView() {} };
  }
}

/**
 * Keep unsent changes: flush when the page is hidden, retry when back online, warn on leaving.
 * @param {Autosave} autosave
 * @param {boolean} readOnly
 */
function installPageGuards(autosave, readOnly) {
  window.addEventListener("online", () => autosave.retryNow());
  document.addEventListener("visibilitychange", () => {
    if (document.visibilityState === "hidden" && autosave.dirty.size) autosave.flush();
  });
  window.addEventListener("beforeunload", (event) => {
    if (!readOnly && autosave.hasUnsent) {
      event.preventDefault();
      event.returnValue = "";
    }
  });
}

async function main() {
  const configNode = document.getElementById("tool-config");
  const config = JSON.parse(configNode?.textContent || "{}");
  const root = document.getElementById("tool") ?? document.body.appendChild(h("div"));
  document.body.classList.add("gl-tool-page");
  ensureStylesheet();
  const api = new Api({ base: config.api_base ?? "/api/", csrfToken: config.csrf_token });
  const gl = { config, api, ready: false };
  /** @type {any} */ (window).gesturelab = gl;

  let detail;
  try {
    detail = await api.getAssignment(config.assignment_id);
  } catch (error) {
    root.replaceChildren(
      h("p", { className: "error" }, `Could not load the assignment: ${/** @type {Error} */ (error).message}`),
    );
    return;
  }
  const ui = layout(root);
  const { showMessage, edit } = createMessages(ui.message);
  const { project, take } = detail;
  const kind = project.kind;
  const readOnly = Boolean(config.read_only || detail.read_only);
  const fps = take.fps > 0 ? take.fps : 30;
  const labels = new Labels(detail.labels);
  const words = [...detail.words].sort((a, b) => a.start - b.start);
  root.dataset.kind = kind;
  root.classList.toggle("read-only", readOnly);
  ui.title.append(
    h("strong", {}, take.stem),
    h("span", { className: "muted" }, ` · ${project.name}${readOnly ? " · read-only" : ""}`),
  );
  if (detail.purpose === "qualification") {
    // Raters should know which takes are checked against a reference before real work.
    const title =
      "This take has a reference annotation: your segments are compared with it " +
      "before you are given takes to annotate for real.";
    ui.title.append(h("span", { className: "practice-badge", id: "practice-badge", title }, "Practice take"));
  }

  // --- media -------------------------------------------------------------------------------
  const [source, peaks] = await Promise.all([
    mediaSource(take.media.audio),
    fetch(take.media.peaks, { credentials: "same-origin" })
      .then((r) => (r.ok ? r.json() : null))
      .catch(() => /** @type {any} */ (null)),
  ]);
  const audio = createClock({ src: source.src, container: ui.player });
  await whenReady(audio).catch((error) => showMessage(error.message, "error"));
  const duration = take.duration;
  const player = await playerLoad(take, audio, ui.player);

  // --- state, autosave, playback -----------------------------------------------------------
  const state = new AnnotationState({
    kind,
    duration,
    allowOverlaps: Boolean(project.allow_overlaps),
    minLength: Math.max(0.001, 1 / fps),
  });
  state.load(detail.segments);
  const autosave = new Autosave({ state, api, assignmentId: detail.id, readOnly });
  const playback = new Playback({ audio, duration, speedNode: ui.speed });
  const seek = playback.seek.bind(playback);

  // --- views -------------------------------------------------------------------------------
  /** @type {() => Promise<void>} */
  let submit = async () => {};
  /** @type {ReturnType<typeof createActions> | null} */
  let actions = null;
  const panel = new Panel({
    container: ui.panel,
    state,
    labels,
    kind,
    words,
    project,
    readOnly,
    edit,
    seek,
    onSubmit: () => submit(),
    onFill: () => actions?.fillNeutral(),
  });
  const timeline = new Timeline({
    container: ui.timeline,
    media: audio,
    duration,
    peaks,
    words,
    state,
    labels,
    kind,
    readOnly,
    frameSeconds: 1 / fps,
    needsKeywords: (/** @type {any} */ s) => panel.needsKeywords(s),
    onSeek: (/** @type {number} */ t) => seek(t),
    onMessage: showMessage,
  });

  // --- keys, help, actions -----------------------------------------------------------------
  const keymap = buildKeymap({ kind, labels });
  const help = createHelp({ overlay: ui.overlay, opener: ui.help, keymap, readOnly });
  actions = createActions({
    audio,
    playback,
    state,
    labels,
    panel,
    timeline,
    player,
    help,
    words,
    pendingNode: ui.pending,
    fps,
    readOnly,
    showMessage,
    edit,
  });
  installKeys({
    bindings: keymap,
    actions,
    isReadOnly: () => readOnly,
    onBlocked: () => showMessage("Read-only: this annotation can't be changed.", "warn"),
    isOverlayOpen: () => help.isOpen(),
  });

  // --- autosave on screen, submit, heartbeat -----------------------------------------------
  const { renderConflicts } = installAutosaveUi({
    autosave,
    state,
    panel,
    saveNode: ui.save,
    conflictsNode: ui.conflicts,
    showMessage,
  });
  const { restored, conflicts } = autosave.start(detail.segments);
  renderConflicts();
  if (restored)
    showMessage(`Restored ${restored} unsent change${restored === 1 ? "" : "s"} from this browser; sending them now.`);
  if (conflicts)
    showMessage(
      `${conflicts} change${conflicts === 1 ? "" : "s"} kept in this browser conflict with the server.`,
      "warn",
    );
  installPageGuards(autosave, readOnly);
  submit = createSubmit({
    api,
    autosave,
    panel,
    assignmentId: detail.id,
    nextUrl: config.next_url,
    readOnly,
    showMessage,
  });
  startHeartbeat({ api, audio, assignmentId: detail.id, readOnly, showMessage });

  // --- the loop: the audio clock drives everything -----------------------------------------
  ui.frame.title = `Motion frame at ${player.fps ?? 30} fps`;
  const loopStats = startLoop({ audio, playback, player, timeline, timeNode: ui.time, frameNode: ui.frame, duration });

  Object.assign(gl, {
    detail,
    audio,
    player,
    timeline,
    panel,
    state,
    autosave,
    keymap,
    labels,
    actions,
    loopStats,
    ready: true,
  });
  root.dataset.ready = "true";
  // For benchmarks and the browser's performance panel.
  performance.mark("gesturelab:ready");
}

main().catch((error) => {
  console.error(error);
  const root = document.getElementById("tool") ?? document.body;
  root.prepend(h("p", { className: "error" }, `The tool failed to start: ${error.message}`));
});
