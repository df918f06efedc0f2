// @ts-check
// The tool's message line, and the wrapper that turns a refused edit into a warning there.

import { EditError } from "./state.js";

/**
 * Return showMessage(text, level) for the message node and edit(fn), which runs an edit and
 * shows an EditError as a warning instead of throwing it.
 * @param {HTMLElement} node
 */
export function createMessages(node) {
  /** @type {ReturnType<typeof setTimeout> | undefined} */
  let timer;
  /**
   * @param {string} text
   * @param {"info" | "warn" | "error"} [level]
   */
  function showMessage(text, level = "info") {
    node.textContent = text;
    node.dataset.level = level;
    node.hidden = false;
    clearTimeout(timer);
    if (level !== "error") timer = setTimeout(() => (node.hidden = true), 4000);
  }
  /**
   * @template T
   * @param {() => T} fn
   * @returns {T | undefined}
   */
  function edit(fn) {
    try {
      return fn();
    } catch (error) {
      if (error instanceof EditError) showMessage(error.message, "warn");
      else throw error;
      return undefined;
    }
  }
  return { showMessage, edit };
}

/** @typedef {ReturnType<typeof createMessages>["showMessage"]} ShowMessage */
