// @ts-check
// The autosave queue on screen: the save indicator, the conflict boxes (re-apply mine / keep
// the saved version) and the messages for rejected, fatal and storage errors.

import { button, h } from "../dom.js";

/**
 * Listen to the autosave queue's events and return renderConflicts(), which redraws the boxes.
 * @param {{
 *   autosave: import("./autosave.js").Autosave,
 *   state: import("./state.js").AnnotationState,
 *   panel: import("./panel.js").Panel,
 *   saveNode: HTMLElement,
 *   conflictsNode: HTMLElement,
 *   showMessage: import("./messages.js").ShowMessage,
 * }} options
 */
export function installAutosaveUi({ autosave, state, panel, saveNode, conflictsNode, showMessage }) {
  /** @param {any} s */
  const describe = (s) => (s ? panel.describe(s) : "");

  function renderStatus() {
    const st = autosave.status;
    saveNode.textContent = st.label;
    saveNode.dataset.state = st.state;
    if (st.state === "offline" && autosave.lastError) saveNode.title = autosave.lastError.message;
    else saveNode.removeAttribute("title");
  }

  function renderConflicts() {
    conflictsNode.replaceChildren();
    for (const c of autosave.conflicts.values()) {
      const which = describe(c.local ?? c.server);
      const what = !c.server
        ? "was deleted in another tab or session. Your version is kept here."
        : !c.local
          ? "was changed in another tab or session after you deleted it here. The saved version is shown again."
          : "was changed in another tab or session. The saved version is shown; yours is kept here.";
      const again = button(c.local ? "Re-apply mine" : "Delete it anyway", {
        className: "small",
        onclick: () => {
          try {
            const id = autosave.reapply(c.id);
            if (id) state.select(id);
          } catch (error) {
            showMessage(`Could not re-apply: ${/** @type {Error} */ (error).message}`, "error");
          }
          renderConflicts();
        },
      });
      const drop = button("Keep the saved version", {
        className: "small secondary",
        onclick: () => {
          autosave.discard(c.id);
          renderConflicts();
        },
      });
      const box = h(
        "div",
        { className: "conflict", dataset: { id: String(c.id) } },
        h("strong", {}, "Conflict: "),
        `segment ${which} ${what} `,
        c.server && c.local
          ? h("span", { className: "hint" }, `(saved: ${describe(c.server)}; yours: ${describe(c.local)}) `)
          : null,
        again,
        " ",
        drop,
      );
      conflictsNode.append(box);
    }
    renderStatus();
  }

  autosave.addEventListener("status", renderStatus);
  autosave.addEventListener("conflict", renderConflicts);
  autosave.addEventListener("rejected", (e) => {
    const { detail } = /** @type {CustomEvent} */ (e);
    showMessage(`Segment ${describe(state.get(detail.id))} was not saved: ${detail.error.message}`, "error");
  });
  autosave.addEventListener("fatal", (e) => {
    const { error } = /** @type {CustomEvent} */ (e).detail;
    const text =
      error.code === "lease_lost" || error.code === "read_only"
        ? error.message
        : `${error.message} (HTTP ${error.status})`;
    showMessage(`Changes are not being saved: ${text}. They are kept in this browser.`, "error");
  });
  autosave.addEventListener("storage-error", () =>
    showMessage("This browser refused to keep a local copy of unsent changes.", "warn"),
  );
  return { renderConflicts };
}
