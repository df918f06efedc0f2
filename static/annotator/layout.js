// @ts-check
// The tool page's frame: its stylesheet and the empty regions the other modules fill.

import { button, h } from "../dom.js";

/** Add tool.css to the page unless a stylesheet link to it is already there. */
export function ensureStylesheet() {
  const present = [...document.querySelectorAll('link[rel="stylesheet"]')].some((l) =>
    /** @type {HTMLLinkElement} */ (l).href.endsWith("/css/tool.css"),
  );
  if (!present) {
    const href = new URL("../css/tool.css", import.meta.url).href;
    document.head.append(h("link", { rel: "stylesheet", href }));
  }
}

/**
 * Return the tool's regions after replacing the root's content with them.
 * @param {HTMLElement} root
 */
export function layout(root) {
  root.replaceChildren();
  root.classList.add("tool");
  const title = h("div", { className: "tool-title" });
  const time = h("span", { className: "tool-time", id: "tool-time" });
  const frame = h("span", { className: "tool-frame", id: "tool-frame" });
  const speed = h("span", { className: "tool-speed", id: "tool-speed", title: "Playback speed ([ and ])" });
  const pending = h("span", { className: "tool-pending", id: "tool-pending" });
  const save = h("span", { className: "save-state", id: "save-state", role: "status", "aria-live": "polite" });
  const help = button("? Keys", { className: "help-button", id: "help-button" });
  const status = h("div", { className: "tool-status" }, time, frame, speed, pending, save, help);
  const bar = h("header", { className: "tool-bar" }, title, status);

  const conflicts = h("div", { className: "tool-conflicts", id: "conflicts" });
  const message = h("div", { className: "tool-message", id: "tool-message", "aria-live": "polite" });
  const alerts = h("div", { className: "tool-alerts", id: "tool-alerts" }, conflicts, message);

  const player = h("div", { className: "tool-player", id: "player" });
  const panel = h("aside", { className: "tool-panel", id: "panel" });
  const timeline = h("div", { className: "tool-timeline", id: "timeline" });
  const overlay = h("div", {
    className: "help-overlay",
    id: "help-overlay",
    hidden: true,
    role: "dialog",
    "aria-label": "Keyboard shortcuts",
  });
  root.append(bar, alerts, player, panel, timeline, overlay);
  return {
    bar,
    title,
    time,
    frame,
    speed,
    pending,
    save,
    help,
    alerts,
    message,
    conflicts,
    player,
    panel,
    timeline,
    overlay,
  };
}

/** @typedef {ReturnType<typeof layout>} ToolUi */
