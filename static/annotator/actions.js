// @ts-check
// What the tool's keys do: every action the key map names, acting on the audio clock, the
// annotation state and the views. Read-only checks are the key map's (installKeys).

import { formatTime } from "../timeline/viewport.js";
import { KEYWORD_CONTEXT_S, keywordOffered } from "./panel.js";

/**
 * Return the actions object for installKeys, plus the pending-start marker it keeps.
 * @param {{
 *   audio: HTMLMediaElement,
 *   playback: import("./playback.js").Playback,
 *   state: import("./state.js").AnnotationState,
 *   labels: import("./labels.js").Labels,
 *   panel: import("./panel.js").Panel,
 *   timeline: import("../timeline/timeline.js").Timeline,
 *   player: { resetView(): void },
 *   help: { toggle(show?: boolean): void, isOpen(): boolean },
 *   words: { index: number, start: number, end: number, text: string }[],
 *   pendingNode: HTMLElement,
 *   fps: number,
 *   readOnly: boolean,
 *   showMessage: import("./messages.js").ShowMessage,
 *   edit: <T>(fn: () => T) => T | undefined,
 * }} tool
 */
export function createActions(tool) {
  const { audio, playback, state, labels, panel, timeline, player, help, words, fps, readOnly } = tool;
  const { showMessage, edit } = tool;
  const frameS = 1 / fps;
  const duration = playback.duration;
  /** @type {number | null} */
  let pendingStart = null;
  /** @type {string | null} */
  let intensityPref = null;
  const seek = playback.seek.bind(playback);

  function target() {
    return state.selected ?? state.segmentAt(audio.currentTime);
  }
  function needTarget() {
    const s = target();
    if (!s) showMessage("Select a segment first (n / p, or click it).", "warn");
    return s;
  }
  /** @param {number | null} t */
  function setPending(t) {
    pendingStart = t;
    timeline.setPending(t);
    tool.pendingNode.textContent = t == null ? "" : `● start at ${formatTime(t)} — Shift+A ends it`;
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

  return {
    playPause() {
      playback.playUntil = null;
      if (audio.paused) audio.play().catch((e) => showMessage(`Cannot play: ${e.message}`, "error"));
      else audio.pause();
    },
    /** @param {number} d */
    stepFrame(d) {
      if (!audio.paused) audio.pause();
      playback.playUntil = null;
      seek((Math.round(audio.currentTime * fps) + d) / fps);
    },
    /** @param {number} d */
    stepSeconds(d) {
      seek(audio.currentTime + d);
    },
    /** @param {"start" | "end"} where */
    goTo(where) {
      seek(where === "start" ? 0 : duration);
    },
    /** @param {number} delta */
    speed(delta) {
      playback.setSpeed(audio.playbackRate + delta);
    },
    speedReset() {
      playback.setSpeed(1);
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
      if (help.isOpen()) help.toggle(false);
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
      return undefined;
    },
    /** @param {number} frames */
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
    /** @param {string} type */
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
    /** @param {string} intensity */
    setIntensity(intensity) {
      const s = needTarget();
      if (!s) return;
      const type = labels.level(s.level)?.type;
      if (type && labels.isGraded(type)) {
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
      // A chosen keyword can always be taken off; a new one must be among the words offered.
      if (!s.keywords.includes(word.index) && !keywordOffered(word, s)) {
        showMessage(
          `“${word.text}” is more than ${KEYWORD_CONTEXT_S} s from this segment: move the playhead to a word near it.`,
          "warn",
        );
        return;
      }
      panel.toggleKeyword(s.id, word.index);
    },
    /** @param {number} id */
    setEmotion(id) {
      const s = needTarget();
      if (s) edit(() => state.update(s.id, { emotion: id }, { label: "emotion" }));
    },
    fillNeutral,
    /** @param {number} d */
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
      help.toggle();
    },
  };
}
