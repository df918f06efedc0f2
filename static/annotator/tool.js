// The annotation tool's entry point: reads #tool-config, loads GET /api/assignments/{id}, builds
// the player (skeleton or video on the audio clock), the timeline, the side panel, the key map
// and the autosave queue, then runs one animation loop that reads audio.currentTime.
// For tests and debugging everything lives on window.gesturelab.

import { Api, ApiError } from "./api.js";
import { Autosave } from "./autosave.js";
import { buildKeymap, installKeys, renderHelp } from "./keys.js";
import { Labels } from "./labels.js";
import { Panel } from "./panel.js";
import { AnnotationState, EditError } from "./state.js";
import { createClock, mediaSource, whenReady } from "../player/media.js";
import { loadSkeletonPlayer, VideoPlayer } from "../player/player.js";
import { Timeline } from "../timeline/timeline.js";
import { formatTime } from "../timeline/viewport.js";

const HEARTBEAT_S = 60;

function h(tag, className = "", text = "") {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text) node.textContent = text;
  return node;
}

function ensureStylesheet() {
  const href = new URL("../css/tool.css", import.meta.url).href;
  const present = [...document.querySelectorAll('link[rel="stylesheet"]')].some((l) =>
    l.href.endsWith("/css/tool.css"),
  );
  if (!present) {
    const link = document.createElement("link");
    link.rel = "stylesheet";
    link.href = href;
    document.head.append(link);
  }
}

function layout(root) {
  root.replaceChildren();
  root.classList.add("tool");
  const bar = h("header", "tool-bar");
  const title = h("div", "tool-title");
  const status = h("div", "tool-status");
  const time = h("span", "tool-time");
  time.id = "tool-time";
  const frame = h("span", "tool-frame");
  frame.id = "tool-frame";
  const speed = h("span", "tool-speed");
  speed.id = "tool-speed";
  speed.title = "Playback speed ([ and ])";
  const pending = h("span", "tool-pending");
  pending.id = "tool-pending";
  const save = h("span", "save-state");
  save.id = "save-state";
  save.setAttribute("role", "status");
  save.setAttribute("aria-live", "polite");
  const help = h("button", "help-button", "? Keys");
  help.type = "button";
  help.id = "help-button";
  help.addEventListener("mousedown", (e) => e.preventDefault());
  status.append(time, frame, speed, pending, save, help);
  bar.append(title, status);

  const alerts = h("div", "tool-alerts");
  alerts.id = "tool-alerts";
  const message = h("div", "tool-message");
  message.id = "tool-message";
  message.setAttribute("aria-live", "polite");
  const conflicts = h("div", "tool-conflicts");
  conflicts.id = "conflicts";
  alerts.append(conflicts, message);

  const player = h("div", "tool-player");
  player.id = "player";
  const panel = h("aside", "tool-panel");
  panel.id = "panel";
  const timeline = h("div", "tool-timeline");
  timeline.id = "timeline";
  const overlay = h("div", "help-overlay");
  overlay.id = "help-overlay";
  overlay.hidden = true;
  overlay.setAttribute("role", "dialog");
  overlay.setAttribute("aria-label", "Keyboard shortcuts");
  root.append(bar, alerts, player, panel, timeline, overlay);
  return { bar, title, time, frame, speed, pending, save, help, alerts, message, conflicts, player, panel, timeline, overlay };
}

async function main() {
  const configNode = document.getElementById("tool-config");
  const config = JSON.parse(configNode?.textContent || "{}");
  const root = document.getElementById("tool") ?? document.body.appendChild(h("div"));
  document.body.classList.add("gl-tool-page");
  ensureStylesheet();
  const api = new Api({ base: config.api_base ?? "/api/", csrfToken: config.csrf_token });
  const gl = (window.gesturelab = { config, api, ready: false });

  let detail;
  try {
    detail = await api.getAssignment(config.assignment_id);
  } catch (error) {
    root.replaceChildren(h("p", "error", `Could not load the assignment: ${error.message}`));
    return;
  }
  const ui = layout(root);
  const { project, take } = detail;
  const kind = project.kind;
  const readOnly = Boolean(config.read_only || detail.read_only);
  const fps = take.fps > 0 ? take.fps : 30;
  const frameS = 1 / fps;
  const labels = new Labels(detail.labels);
  const words = [...detail.words].sort((a, b) => a.start - b.start);
  root.dataset.kind = kind;
  root.classList.toggle("read-only", readOnly);
  ui.title.append(
    h("strong", "", take.stem),
    h("span", "muted", ` · ${project.name}${readOnly ? " · read-only" : ""}`),
  );
  if (detail.purpose === "qualification") {
    // Raters should know which takes are checked against a reference before real work.
    const practice = h("span", "practice-badge", "Practice take");
    practice.id = "practice-badge";
    practice.title =
      "This take has a reference annotation: your segments are compared with it " +
      "before you are given takes to annotate for real.";
    ui.title.append(practice);
  }

  // --- media -------------------------------------------------------------------------------
  const [source, peaks] = await Promise.all([
    mediaSource(take.media.audio),
    fetch(take.media.peaks, { credentials: "same-origin" })
      .then((r) => (r.ok ? r.json() : null))
      .catch(() => null),
  ]);
  const audio = createClock({ src: source.src, container: ui.player });
  await whenReady(audio).catch((error) => showMessage(error.message, "error"));
  const duration = take.duration;

  let player;
  try {
    if (take.media.video) {
      const video = await mediaSource(take.media.video);
      player = new VideoPlayer({ container: ui.player, clock: audio, src: video.src, fps: 30 });
    } else {
      player = await loadSkeletonPlayer({
        container: ui.player,
        clock: audio,
        skeletonUrl: take.media.playback_skeleton,
        motionUrl: take.media.playback_motion,
      });
    }
  } catch (error) {
    ui.player.append(h("p", "player-error", `Motion unavailable: ${error.message}`));
    player = { currentFrame: 0, fps: 30, frameCount: 0, tick: () => 0, resetView() {} };
  }

  // --- state, autosave ---------------------------------------------------------------------
  const state = new AnnotationState({
    kind,
    duration,
    allowOverlaps: Boolean(project.allow_overlaps),
    minLength: Math.max(0.001, frameS),
  });
  state.load(detail.segments);
  const autosave = new Autosave({ state, api, assignmentId: detail.id, readOnly });

  // --- messages ----------------------------------------------------------------------------
  let messageTimer = null;
  function showMessage(text, level = "info") {
    ui.message.textContent = text;
    ui.message.dataset.level = level;
    ui.message.hidden = false;
    clearTimeout(messageTimer);
    if (level !== "error") messageTimer = setTimeout(() => (ui.message.hidden = true), 4000);
  }
  function edit(fn) {
    try {
      return fn();
    } catch (error) {
      if (error instanceof EditError) showMessage(error.message, "warn");
      else throw error;
      return undefined;
    }
  }

  // --- playback ----------------------------------------------------------------------------
  let playUntil = null;
  let pendingStart = null;
  const clampT = (t) => Math.min(duration, Math.max(0, t));
  function seek(t, until = null) {
    audio.currentTime = clampT(t);
    if (until != null) {
      playUntil = until;
      audio.play().catch(() => {});
    }
  }
  function setSpeed(rate) {
    audio.playbackRate = Math.min(2, Math.max(0.1, Math.round(rate * 10) / 10));
    ui.speed.textContent = `${audio.playbackRate.toFixed(1)}×`;
  }
  setSpeed(1);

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
    onSubmit: submit,
    onFill: fillNeutral,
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
    frameSeconds: frameS,
    needsKeywords: (s) => panel.needsKeywords(s),
    onSeek: (t) => seek(t),
    onMessage: showMessage,
  });

  function target() {
    return state.selected ?? state.segmentAt(audio.currentTime);
  }
  function needTarget() {
    const s = target();
    if (!s) showMessage("Select a segment first (n / p, or click it).", "warn");
    return s;
  }
  function setPending(t) {
    pendingStart = t;
    timeline.setPending(t);
    ui.pending.textContent = t == null ? "" : `● start at ${formatTime(t)} — Shift+A ends it`;
  }
  function markEnd() {
    const t = audio.currentTime;
    if (pendingStart != null) {
      const range = state.fitRange(pendingStart, t);
      if (!range) {
        showMessage("No room for a segment there (it would overlap or is too short).", "warn");
        return;
      }
      edit(() => state.create({ start: range[0], end: range[1] }));
      setPending(null);
      return;
    }
    const s = state.selected;
    if (!s) {
      showMessage("Press a to mark a start first.", "warn");
      return;
    }
    const [lo, hi] = state.edgeLimits(s.id, "end");
    if (t < lo || t > hi) {
      showMessage("The end can't go there (before the start or across a neighbour).", "warn");
      return;
    }
    edit(() => state.update(s.id, { end: t }, { label: "set end" }));
  }
  function fillNeutral() {
    if (readOnly) return;
    const gaps = state.gaps();
    if (!gaps.length) {
      showMessage("There are no gaps to fill.");
      return;
    }
    edit(() =>
      state.transaction("fill the rest as neutral", () => {
        for (const [start, end] of gaps) state.create({ start, end, emotion: labels.neutral }, { select: false });
      }),
    );
    showMessage(`Filled ${gaps.length} gap${gaps.length === 1 ? "" : "s"} with neutral.`);
  }

  let intensityPref = null;
  const actions = {
    playPause() {
      playUntil = null;
      if (audio.paused) audio.play().catch((e) => showMessage(`Cannot play: ${e.message}`, "error"));
      else audio.pause();
    },
    stepFrame(d) {
      if (!audio.paused) audio.pause();
      playUntil = null;
      seek((Math.round(audio.currentTime * fps) + d) / fps);
    },
    stepSeconds(d) {
      seek(audio.currentTime + d);
    },
    goTo(where) {
      seek(where === "start" ? 0 : duration);
    },
    speed(delta) {
      setSpeed(audio.playbackRate + delta);
    },
    speedReset() {
      setSpeed(1);
    },
    playSegment() {
      const s = needTarget();
      if (s) seek(s.start, s.end);
    },
    markStart() {
      setPending(audio.currentTime);
    },
    markEnd,
    markToggle() {
      if (pendingStart == null) setPending(audio.currentTime);
      else markEnd();
    },
    cancel() {
      if (!ui.overlay.hidden) toggleHelp(false);
      else if (pendingStart != null) setPending(null);
      else state.select(null);
    },
    nextSegment() {
      const s = state.step(1, audio.currentTime);
      if (s) seek(s.start);
      else showMessage("No next segment.");
    },
    prevSegment() {
      const s = state.step(-1, audio.currentTime);
      if (s) seek(s.start);
      else showMessage("No previous segment.");
    },
    toggleEdge() {
      if (!state.selected) return false;
      state.toggleEdge();
      if (audio.paused) seek(state.selected[state.selectedEdge]);
    },
    nudge(frames) {
      const s = state.selected;
      if (!s) {
        showMessage("Select a segment first.", "warn");
        return;
      }
      const edge = state.selectedEdge;
      const [lo, hi] = state.edgeLimits(s.id, edge);
      const value = Math.min(hi, Math.max(lo, s[edge] + frames * frameS));
      if (Math.abs(value - s[edge]) < 0.0005) {
        showMessage(`The ${edge} can't move further (a neighbour or the other edge is there).`, "warn");
        return;
      }
      edit(() => state.update(s.id, { [edge]: value }, { label: `nudge ${edge}` }));
      if (audio.paused) seek(state.get(s.id)[edge]);
    },
    deleteSegment() {
      const s = state.selected;
      if (s) edit(() => state.remove(s.id));
    },
    undo() {
      const label = state.undo();
      showMessage(label ? `Undone: ${label}` : "Nothing to undo.");
    },
    redo() {
      const label = state.redo();
      showMessage(label ? `Redone: ${label}` : "Nothing to redo.");
    },
    toggleRelated() {
      const s = needTarget();
      if (s) edit(() => state.update(s.id, { related: s.related !== true }, { label: "related" }));
    },
    setType(type) {
      const s = needTarget();
      if (!s) return;
      let level;
      if (labels.isGraded(type)) {
        const currentIntensity = labels.level(s.level)?.intensity;
        level = labels.levelFor(type, currentIntensity ?? intensityPref ?? "low");
      } else {
        level = labels.levelFor(type);
      }
      intensityPref = null;
      panel.intensityHint = null;
      if (level != null) edit(() => state.update(s.id, { level }, { label: "level" }));
    },
    setIntensity(intensity) {
      const s = needTarget();
      if (!s) return;
      const type = labels.level(s.level)?.type;
      if (labels.isGraded(type)) {
        edit(() => state.update(s.id, { level: labels.levelFor(type, intensity) }, { label: "intensity" }));
      } else {
        intensityPref = intensity;
        panel.intensityHint = intensity;
        panel.render();
        showMessage(`Intensity ${intensity}: now press d, i or m for the type.`);
      }
    },
    cycleFlag() {
      const s = needTarget();
      if (!s) return;
      const order = ["", ...labels.flags];
      const flag = order[(order.indexOf(s.flag) + 1) % order.length];
      edit(() => state.update(s.id, { flag }, { label: "flag" }));
    },
    toggleKeywordHere() {
      const s = needTarget();
      if (!s) return;
      const t = audio.currentTime;
      const word = words.find((w) => w.start <= t && t <= w.end);
      if (!word) {
        showMessage("No word under the playhead.", "warn");
        return;
      }
      panel.toggleKeyword(s.id, word.index);
    },
    setEmotion(id) {
      const s = needTarget();
      if (s) edit(() => state.update(s.id, { emotion: id }, { label: "emotion" }));
    },
    fillNeutral,
    zoom(d) {
      timeline.zoom(d);
    },
    zoomFit() {
      timeline.zoomFit();
    },
    resetView() {
      player.resetView();
    },
    help() {
      toggleHelp();
    },
  };

  // --- keys and help -----------------------------------------------------------------------
  const keymap = buildKeymap({ kind, labels });
  function toggleHelp(show = ui.overlay.hidden) {
    ui.overlay.hidden = !show;
  }
  const helpBody = h("div", "help-body");
  const helpHead = h("div", "help-head");
  helpHead.append(h("h2", "", "Keyboard"), h("span", "hint", "? or h toggles · Esc closes"));
  const close = h("button", "help-close", "Close");
  close.type = "button";
  close.addEventListener("click", () => toggleHelp(false));
  helpHead.append(close);
  const helpNote = h(
    "p",
    "hint",
    "Label keys act on the selected segment, or on the segment under the playhead when none is selected. " +
      "Mouse: click the timeline to seek, drag a segment's edge to move it, drag on the empty segment row to draw one, wheel to zoom, Shift+wheel to scroll.",
  );
  renderHelp(helpBody, keymap, { readOnly });
  ui.overlay.append(helpHead, helpNote, helpBody);
  ui.help.addEventListener("click", () => toggleHelp());
  installKeys({
    bindings: keymap,
    actions,
    isReadOnly: () => readOnly,
    onBlocked: () => showMessage("Read-only: this annotation can't be changed.", "warn"),
  });

  // --- autosave UI -------------------------------------------------------------------------
  function describe(s) {
    return s ? panel.describe(s) : "";
  }
  function renderStatus() {
    const st = autosave.status;
    ui.save.textContent = st.label;
    ui.save.dataset.state = st.state;
    if (st.state === "offline" && autosave.lastError) ui.save.title = autosave.lastError.message;
    else ui.save.removeAttribute("title");
  }
  function renderConflicts() {
    ui.conflicts.replaceChildren();
    for (const c of autosave.conflicts.values()) {
      const box = h("div", "conflict");
      box.dataset.id = c.id;
      const which = describe(c.local ?? c.server);
      const what = !c.server
        ? "was deleted in another tab or session. Your version is kept here."
        : !c.local
          ? "was changed in another tab or session after you deleted it here. The saved version is shown again."
          : "was changed in another tab or session. The saved version is shown; yours is kept here.";
      box.append(h("strong", "", "Conflict: "), document.createTextNode(`segment ${which} ${what} `));
      if (c.server && c.local) {
        box.append(h("span", "hint", `(saved: ${describe(c.server)}; yours: ${describe(c.local)}) `));
      }
      const again = h("button", "small", c.local ? "Re-apply mine" : "Delete it anyway");
      again.type = "button";
      again.addEventListener("mousedown", (e) => e.preventDefault());
      again.addEventListener("click", () => {
        try {
          const id = autosave.reapply(c.id);
          if (id) state.select(id);
        } catch (error) {
          showMessage(`Could not re-apply: ${error.message}`, "error");
        }
        renderConflicts();
      });
      const drop = h("button", "small secondary", "Keep the saved version");
      drop.type = "button";
      drop.addEventListener("mousedown", (e) => e.preventDefault());
      drop.addEventListener("click", () => {
        autosave.discard(c.id);
        renderConflicts();
      });
      box.append(again, " ", drop);
      ui.conflicts.append(box);
    }
    renderStatus();
  }
  autosave.addEventListener("status", renderStatus);
  autosave.addEventListener("conflict", renderConflicts);
  autosave.addEventListener("rejected", (e) => {
    const s = state.get(e.detail.id);
    showMessage(`Segment ${describe(s)} was not saved: ${e.detail.error.message}`, "error");
  });
  autosave.addEventListener("fatal", (e) => {
    const { error } = e.detail;
    const text =
      error.code === "lease_lost" || error.code === "read_only"
        ? error.message
        : `${error.message} (HTTP ${error.status})`;
    showMessage(`Changes are not being saved: ${text}. They are kept in this browser.`, "error");
  });
  autosave.addEventListener("storage-error", () =>
    showMessage("This browser refused to keep a local copy of unsent changes.", "warn"),
  );
  const { restored, conflicts } = autosave.start(detail.segments);
  renderConflicts();
  if (restored) showMessage(`Restored ${restored} unsent change${restored === 1 ? "" : "s"} from this browser; sending them now.`);
  if (conflicts) showMessage(`${conflicts} change${conflicts === 1 ? "" : "s"} kept in this browser conflict with the server.`, "warn");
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

  // --- submit ------------------------------------------------------------------------------
  async function submit() {
    if (readOnly) return;
    if (!window.confirm("Submit this take? You cannot change it afterwards.")) return;
    panel.showProblems([], "");
    if (autosave.conflicts.size) {
      panel.showProblems([], "Resolve the conflicts at the top first.");
      return;
    }
    const sent = await autosave.flush();
    if (!sent) {
      panel.showProblems([], `${autosave.pendingCount()} change(s) are not saved yet; try again when the indicator says Saved.`);
      return;
    }
    try {
      await api.submit(detail.id);
      showMessage("Submitted. Thank you!");
      window.location.assign(config.next_url || "/");
    } catch (error) {
      if (error instanceof ApiError && error.status === 422) {
        panel.showProblems(error.details?.problems ?? [], error.message || "The annotation is incomplete:");
      } else {
        panel.showProblems([], `Submit failed: ${error.message}`);
      }
    }
  }

  // --- heartbeat (lease + active time) -----------------------------------------------------
  let lastInput = Date.now();
  let activeSeconds = 0;
  for (const type of ["keydown", "pointerdown", "wheel"]) {
    window.addEventListener(type, () => (lastInput = Date.now()), { passive: true, capture: true });
  }
  if (!readOnly) {
    setInterval(() => {
      if (document.visibilityState === "visible" && (!audio.paused || Date.now() - lastInput < 30000)) {
        activeSeconds += 1;
      }
    }, 1000);
    setInterval(async () => {
      const seconds = activeSeconds;
      activeSeconds = 0;
      try {
        await api.heartbeat(detail.id, seconds);
      } catch (error) {
        if (!error.retryable) {
          showMessage(`Your hold on this take ended: ${error.message}`, "error");
        } else {
          activeSeconds += seconds;
        }
      }
    }, HEARTBEAT_S * 1000);
  }

  // --- the loop: the audio clock drives everything -----------------------------------------
  let shownTime = -1;
  let shownFrame = -1;
  ui.frame.title = `Motion frame at ${player.fps ?? 30} fps`;
  // How long each loop body takes (tests check it stays far below a 60 Hz frame).
  const loopStats = { frames: 0, totalMs: 0, maxMs: 0 };
  function loop() {
    const started = performance.now();
    let t = audio.currentTime;
    if (playUntil != null && !audio.paused && t >= playUntil) {
      audio.pause();
      audio.currentTime = playUntil;
      t = playUntil;
      playUntil = null;
    }
    const frame = player.tick(t);
    timeline.setTime(t, !audio.paused);
    if (t !== shownTime) {
      shownTime = t;
      ui.time.textContent = `${formatTime(t)} / ${formatTime(duration)}`;
    }
    if (frame !== shownFrame) {
      shownFrame = frame;
      ui.frame.textContent = `frame ${frame}`;
    }
    const spent = performance.now() - started;
    loopStats.frames += 1;
    loopStats.totalMs += spent;
    if (spent > loopStats.maxMs) loopStats.maxMs = spent;
    requestAnimationFrame(loop);
  }
  requestAnimationFrame(loop);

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
  const note = document.createElement("p");
  note.className = "error";
  note.textContent = `The tool failed to start: ${error.message}`;
  root.prepend(note);
});
