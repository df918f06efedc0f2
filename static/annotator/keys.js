// @ts-check
// The key map: one list of bindings that drives BOTH the keyboard handler and the help
// overlay, so the overlay lists every key by construction. Pure data + matching functions
// (node --test checks that every listed key reaches its action and none is bound twice);
// `installKeys` and `renderHelp` are the DOM parts.
//
// A binding: {action, keys: ["Shift+A", …], group, description, kinds?: ["semantic"|"emotion"],
// edit?: true (disabled in read-only mode), arg?: any (passed to the action)}.
// Key names: a printed character ("a", "?", "[", ","), a letter with Shift as "Shift+A", or a
// KeyboardEvent.key name ("Space", "ArrowLeft", "Delete", "Enter", "Tab", "Escape", "Home"),
// with "Ctrl+" (Ctrl or ⌘), "Alt+" and "Shift+" prefixes in that order.

const SEMANTIC = ["semantic"];
const EMOTION = ["emotion"];

/**
 * @typedef {{ action: string, arg?: any, keys: string[], group: string, kinds?: string[], edit?: boolean, description: string }} Binding
 */

/**
 * Return the tool's key bindings for a project kind, named from the labels when given.
 * @param {{ kind?: string, labels?: import("./labels.js").Labels | null }} [options]
 * @returns {Binding[]}
 */
export function buildKeymap({ kind = "semantic", labels = null } = {}) {
  const emotionName = (/** @type {number} */ id) => labels?.emotionName(id) ?? String(id);
  const levelName = (/** @type {number} */ level) => labels?.levels.find((l) => l.level === level)?.label ?? level;
  /** @type {Binding[]} */
  const bindings = [
    // Playback
    { action: "playPause", keys: ["Space"], group: "Playback", description: "Play / pause" },
    {
      action: "stepFrame",
      arg: -1,
      keys: ["ArrowLeft"],
      group: "Playback",
      description: "Back one frame (the take's fps)",
    },
    { action: "stepFrame", arg: 1, keys: ["ArrowRight"], group: "Playback", description: "Forward one frame" },
    { action: "stepSeconds", arg: -1, keys: ["Shift+ArrowLeft"], group: "Playback", description: "Back 1 s" },
    { action: "stepSeconds", arg: 1, keys: ["Shift+ArrowRight"], group: "Playback", description: "Forward 1 s" },
    { action: "goTo", arg: "start", keys: ["Home"], group: "Playback", description: "Go to the start of the take" },
    { action: "goTo", arg: "end", keys: ["End"], group: "Playback", description: "Go to the end of the take" },
    { action: "speed", arg: -0.1, keys: ["["], group: "Playback", description: "Slower (−0.1×, down to 0.1×)" },
    { action: "speed", arg: 0.1, keys: ["]"], group: "Playback", description: "Faster (+0.1×, up to 2×)" },
    { action: "speedReset", keys: ["\\"], group: "Playback", description: "Normal speed (1×)" },
    {
      action: "playSegment",
      keys: ["s"],
      group: "Playback",
      description: "Play the selected segment (stops at its end)",
    },
    // Segments
    {
      action: "markStart",
      keys: ["a"],
      group: "Segments",
      edit: true,
      description: "Mark a start at the playhead (works while playing)",
    },
    {
      action: "markEnd",
      keys: ["Shift+A"],
      group: "Segments",
      edit: true,
      description:
        "Mark the end: make the segment from the marked start to the playhead (no start marked: move the selected segment's end here)",
    },
    {
      action: "markToggle",
      keys: ["Enter"],
      group: "Segments",
      edit: true,
      description: "Segmentation mode: 1st press marks a start, 2nd press makes the segment",
    },
    {
      action: "cancel",
      keys: ["Escape"],
      group: "Segments",
      description: "Cancel the marked start / deselect / close this help",
    },
    {
      action: "nextSegment",
      keys: ["n", "Alt+ArrowRight"],
      group: "Segments",
      description: "Select the next segment (and go to its start)",
    },
    {
      action: "prevSegment",
      keys: ["p", "Alt+ArrowLeft"],
      group: "Segments",
      description: "Select the previous segment",
    },
    {
      action: "toggleEdge",
      keys: ["Tab", "Shift+Tab", "e"],
      group: "Segments",
      description: "Switch the selected edge (start ↔ end)",
    },
    {
      action: "nudge",
      arg: -1,
      keys: [","],
      group: "Segments",
      edit: true,
      description: "Move the selected edge back one frame",
    },
    {
      action: "nudge",
      arg: 1,
      keys: ["."],
      group: "Segments",
      edit: true,
      description: "Move the selected edge forward one frame",
    },
    {
      action: "nudge",
      arg: -10,
      keys: ["<"],
      group: "Segments",
      edit: true,
      description: "Move the selected edge back 10 frames",
    },
    {
      action: "nudge",
      arg: 10,
      keys: [">"],
      group: "Segments",
      edit: true,
      description: "Move the selected edge forward 10 frames",
    },
    {
      action: "deleteSegment",
      keys: ["Delete", "Backspace"],
      group: "Segments",
      edit: true,
      description: "Delete the selected segment",
    },
    { action: "undo", keys: ["Ctrl+Z"], group: "Segments", edit: true, description: "Undo" },
    { action: "redo", keys: ["Ctrl+Shift+Z", "Ctrl+Y"], group: "Segments", edit: true, description: "Redo" },
  ];
  if (kind === "semantic") {
    bindings.push(
      {
        action: "toggleRelated",
        keys: ["r"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Semantically related: yes ↔ no",
      },
      {
        action: "setType",
        arg: "none",
        keys: ["0"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: `No gesture (${levelName(0)})`,
      },
      {
        action: "setType",
        arg: "beat",
        keys: ["b"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: `Beat (${levelName(1)})`,
      },
      {
        action: "setType",
        arg: "deictic",
        keys: ["d"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Deictic (keeps the intensity; low if none)",
      },
      {
        action: "setType",
        arg: "iconic",
        keys: ["i"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Iconic",
      },
      {
        action: "setType",
        arg: "metaphoric",
        keys: ["m"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Metaphoric",
      },
      {
        action: "setIntensity",
        arg: "low",
        keys: ["1"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Intensity low (deictic/iconic/metaphoric)",
      },
      {
        action: "setIntensity",
        arg: "mid",
        keys: ["2"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Intensity mid",
      },
      {
        action: "setIntensity",
        arg: "high",
        keys: ["3"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Intensity high (m then 3 = level 10)",
      },
      {
        action: "cycleFlag",
        keys: ["f"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Flag: none → habit → need_cut → none",
      },
      {
        action: "toggleKeywordHere",
        keys: ["k"],
        group: "Semantic labels",
        kinds: SEMANTIC,
        edit: true,
        description: "Toggle the word under the playhead as a keyword of the selected segment",
      },
    );
  } else {
    for (const { id } of labels?.emotions ?? []) {
      bindings.push({
        action: "setEmotion",
        arg: id,
        keys: [String(id)],
        group: "Emotion labels",
        kinds: EMOTION,
        edit: true,
        description: `Class ${id}: ${emotionName(id)}`,
      });
    }
    bindings.push({
      action: "fillNeutral",
      keys: ["Shift+N"],
      group: "Emotion labels",
      kinds: EMOTION,
      edit: true,
      description: "Fill the rest as neutral (a neutral segment in every gap)",
    });
  }
  bindings.push(
    {
      action: "zoom",
      arg: 1,
      keys: ["+", "="],
      group: "View",
      description: "Zoom the timeline in (down to ~2 s; also the mouse wheel)",
    },
    {
      action: "zoom",
      arg: -1,
      keys: ["-", "_"],
      group: "View",
      description: "Zoom the timeline out (whole take; Shift+wheel scrolls)",
    },
    { action: "zoomFit", keys: ["Shift+W"], group: "View", description: "Show the whole take" },
    { action: "resetView", keys: ["v"], group: "View", description: "Reset the 3D view to the front (drag to orbit)" },
    { action: "help", keys: ["?", "h"], group: "View", description: "Show / hide this help" },
  );
  return bindings;
}

/** @type {Record<string, string>} */
const NAMED = {
  " ": "Space",
  Spacebar: "Space",
  Esc: "Escape",
  Left: "ArrowLeft",
  Right: "ArrowRight",
  Up: "ArrowUp",
  Down: "ArrowDown",
  Del: "Delete",
};

/**
 * The key name of a KeyboardEvent-like {key, code, ctrlKey, metaKey, altKey, shiftKey}.
 * @param {{ key: string, code?: string, ctrlKey?: boolean, metaKey?: boolean, altKey?: boolean, shiftKey?: boolean }} event
 * @returns {string | null}
 */
export function eventKeyName(event) {
  let key = NAMED[event.key] ?? event.key;
  if (!key || key === "Unidentified" || ["Shift", "Control", "Alt", "Meta"].includes(key)) {
    return null;
  }
  const ctrl = event.ctrlKey || event.metaKey;
  const alt = event.altKey;
  let shift = event.shiftKey;
  // Digit keys: use the physical digit when a layout (AZERTY) or Alt gives another character.
  const digit = /^(Digit|Numpad)(\d)$/.exec(event.code ?? "");
  if (digit && !shift && !/^\d$/.test(key)) key = digit[2];
  if (key.length === 1) {
    if (/[a-z]/i.test(key)) {
      key = shift ? key.toUpperCase() : key.toLowerCase();
      if (ctrl && !shift) key = key.toUpperCase(); // "Ctrl+Z"
    } else {
      shift = false; // "?" already says Shift was held
    }
  }
  let name = "";
  if (ctrl) name += "Ctrl+";
  if (alt) name += "Alt+";
  if (shift && (key.length > 1 || /[A-Z]/.test(key))) name += "Shift+";
  return name + key;
}

/**
 * Map key name → binding, throwing if one key is bound twice.
 * @param {Binding[]} bindings
 */
export function indexKeymap(bindings) {
  /** @type {Map<string, Binding>} */
  const byKey = new Map();
  for (const binding of bindings) {
    for (const key of binding.keys) {
      if (byKey.has(key)) {
        throw new Error(`key ${key} is bound to ${byKey.get(key).action} and ${binding.action}`);
      }
      byKey.set(key, binding);
    }
  }
  return byKey;
}

/**
 * A KeyboardEvent-like object that produces the given key name (for tests).
 * @param {string} name
 */
export function syntheticEvent(name) {
  // Names never combine a modifier with the "+" key itself, so splitting on "+" is safe.
  const parts = name === "+" ? ["+"] : name.split("+");
  let key = parts.pop();
  const mods = new Set(parts);
  if (key === "Space") key = " ";
  if (/^[a-z]$/i.test(key)) key = mods.has("Shift") ? key.toUpperCase() : key.toLowerCase();
  return {
    key,
    code: /^\d$/.test(key) ? `Digit${key}` : "",
    ctrlKey: mods.has("Ctrl"),
    metaKey: false,
    altKey: mods.has("Alt"),
    shiftKey: mods.has("Shift") || (key.length === 1 && /[?<>_+{}|:"~!@#$%^&*()]/.test(key)),
  };
}

const PRETTY = {
  ArrowLeft: "←",
  ArrowRight: "→",
  ArrowUp: "↑",
  ArrowDown: "↓",
  Backspace: "Backspace",
  Escape: "Esc",
};

/**
 * How a key name is printed in the help overlay.
 * @param {string} name
 */
export function prettyKey(name) {
  if (name === "+") return "+";
  const parts = name.split("+");
  const key = parts.pop();
  return [...parts, /** @type {Record<string, string>} */ (PRETTY)[key] ?? key].join("+");
}

// --- DOM ---------------------------------------------------------------------------------------

/** @param {any} target */
function isTyping(target) {
  if (!target?.tagName) return false;
  const tag = target.tagName.toLowerCase();
  if (tag === "textarea" || target.isContentEditable) return true;
  if (tag === "input") {
    const type = (target.type || "text").toLowerCase();
    return !["checkbox", "radio", "button", "submit", "range"].includes(type);
  }
  return tag === "select";
}

// The actions the help overlay lets through: closing it (Esc, ? or h).
export const OVERLAY_ACTIONS = new Set(["cancel", "help"]);

/**
 * Listen for keys on `target` (the document) and call actions[binding.action](arg, binding).
 * Keys typed into text inputs are left alone, except Escape (blurs the input).
 * While isOverlayOpen() (the help), only the OVERLAY_ACTIONS act: the keys behind it do nothing.
 * @param {{
 *   target?: EventTarget, bindings: Binding[], actions: Record<string, (...args: any[]) => unknown>,
 *   isReadOnly?: () => boolean, onBlocked?: (binding: Binding) => void,
 *   isOverlayOpen?: () => boolean,
 * }} options
 */
export function installKeys({
  target = document,
  bindings,
  actions,
  isReadOnly = () => false,
  onBlocked = () => {},
  isOverlayOpen = () => false,
}) {
  const byKey = indexKeymap(bindings);
  /** @param {Event} e */
  const handler = (e) => {
    const event = /** @type {KeyboardEvent & { target: any }} */ (e);
    if (event.defaultPrevented || event.isComposing) return;
    if (isTyping(event.target)) {
      if (event.key === "Escape") event.target.blur();
      return;
    }
    const name = eventKeyName(event);
    // A focused button or link keeps its own Space / Enter (keyboard users can press it).
    const tag = event.target?.tagName?.toLowerCase();
    if ((name === "Space" || name === "Enter") && (tag === "button" || tag === "a")) return;
    const binding = name && byKey.get(name);
    if (isOverlayOpen() && !(binding && OVERLAY_ACTIONS.has(binding.action))) {
      if (name !== "Tab") event.preventDefault(); // the overlay's Close stays reachable
      return;
    }
    if (!binding) return;
    const action = actions[binding.action];
    if (!action) return;
    if (binding.edit && isReadOnly()) {
      event.preventDefault();
      onBlocked(binding);
      return;
    }
    // An action returns false when it does not apply (e.g. Tab with nothing selected moves
    // the focus as usual).
    if (action(binding.arg, binding, event) !== false) event.preventDefault();
  };
  target.addEventListener("keydown", handler);
  return () => target.removeEventListener("keydown", handler);
}

/**
 * Fill `container` with the help: one table row per binding, grouped, keys as <kbd>.
 * @param {HTMLElement} container
 * @param {Binding[]} bindings
 * @param {{ readOnly?: boolean }} [options]
 */
export function renderHelp(container, bindings, { readOnly = false } = {}) {
  container.replaceChildren();
  /** @type {Map<string, Binding[]>} */
  const groups = new Map();
  for (const b of bindings) {
    if (!groups.has(b.group)) groups.set(b.group, []);
    groups.get(b.group).push(b);
  }
  for (const [group, list] of groups) {
    const section = document.createElement("section");
    const h = document.createElement("h3");
    h.textContent = group;
    const table = document.createElement("table");
    table.className = "help-keys";
    for (const b of list) {
      const tr = document.createElement("tr");
      tr.className = "help-row";
      tr.dataset.action = b.action;
      tr.dataset.keys = b.keys.join(" ");
      if (b.edit && readOnly) tr.classList.add("disabled");
      const keys = document.createElement("td");
      keys.className = "help-key";
      b.keys.forEach((k, i) => {
        if (i) keys.append(" / ");
        const kbd = document.createElement("kbd");
        kbd.textContent = prettyKey(k);
        kbd.dataset.key = k;
        keys.append(kbd);
      });
      const desc = document.createElement("td");
      desc.textContent = b.description;
      tr.append(keys, desc);
      table.append(tr);
    }
    section.append(h, table);
    container.append(section);
  }
}
