// @ts-check
// Submitting the take: confirm, refuse while conflicts or unsent changes remain, then POST and
// go on to the next take, or list the server's problems in the panel.

import { ApiError } from "./api.js";

/**
 * Return submit(), which the panel's Submit button calls.
 * @param {{
 *   api: import("./api.js").Api,
 *   autosave: import("./autosave.js").Autosave,
 *   panel: import("./panel.js").Panel,
 *   assignmentId: number,
 *   nextUrl: string | undefined,
 *   readOnly: boolean,
 *   showMessage: import("./messages.js").ShowMessage,
 * }} options
 */
export function createSubmit({ api, autosave, panel, assignmentId, nextUrl, readOnly, showMessage }) {
  return async function submit() {
    if (readOnly) return;
    if (!window.confirm("Submit this take? You cannot change it afterwards.")) return;
    panel.showProblems([], "");
    if (autosave.conflicts.size) {
      panel.showProblems([], "Resolve the conflicts at the top first.");
      return;
    }
    const sent = await autosave.flush();
    if (!sent) {
      panel.showProblems(
        [],
        `${autosave.pendingCount()} change(s) are not saved yet; try again when the indicator says Saved.`,
      );
      return;
    }
    try {
      await api.submit(assignmentId);
      showMessage("Submitted. Thank you!");
      window.location.assign(nextUrl || "/");
    } catch (error) {
      if (error instanceof ApiError && error.status === 422) {
        panel.showProblems(error.details?.problems ?? [], error.message || "The annotation is incomplete:");
      } else {
        panel.showProblems([], `Submit failed: ${/** @type {Error} */ (error).message}`);
      }
    }
  };
}
