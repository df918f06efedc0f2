// @ts-check
// The keyboard help overlay, rendered from the key map.

import { button, h } from "../dom.js";
import { renderHelp } from "./keys.js";

/**
 * Fill the overlay with the key map's help and return toggle(show) and isOpen().
 * @param {{ overlay: HTMLElement, opener: HTMLElement, keymap: ReturnType<typeof import("./keys.js").buildKeymap>, readOnly: boolean }} options
 */
export function createHelp({ overlay, opener, keymap, readOnly }) {
  /** @param {boolean} [show] */
  function toggle(show = !isOpen()) {
    overlay.hidden = !show;
  }
  const isOpen = () => !overlay.hidden;
  const close = button("Close", { className: "help-close", onclick: () => toggle(false) });
  const head = h(
    "div",
    { className: "help-head" },
    h("h2", {}, "Keyboard"),
    h("span", { className: "hint" }, "? or h toggles · Esc closes"),
    close,
  );
  const note = h(
    "p",
    { className: "hint" },
    "Label keys act on the selected segment, or on the segment under the playhead when none is selected. " +
      "Mouse: click the timeline to seek, drag a segment's edge to move it, drag on the empty segment row to draw one, wheel to zoom, Shift+wheel to scroll.",
  );
  const body = h("div", { className: "help-body" });
  renderHelp(body, keymap, { readOnly });
  overlay.append(head, note, body);
  opener.addEventListener("click", () => toggle());
  return { toggle, isOpen };
}
