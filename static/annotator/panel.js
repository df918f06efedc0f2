// @ts-check
// The side panel: the selected segment's labels (semantic: related, level as type × intensity
// with BEAT's labels, flag, keywords picked by clicking the transcript's words near the
// segment; emotion: one of the classes), the list of segments, and Submit.

import { button, h } from "../dom.js";
import { formatTime } from "../timeline/viewport.js";

export const KEYWORD_CONTEXT_S = 2;

/**
 * Whether a word is offered as a keyword of a segment: it reaches into the segment or within
 * KEYWORD_CONTEXT_S seconds of its edges.
 * @param {{start: number, end: number}} word
 * @param {{start: number, end: number}} segment
 * @returns {boolean}
 */
export function keywordOffered(word, segment) {
  return word.end >= segment.start - KEYWORD_CONTEXT_S && word.start <= segment.end + KEYWORD_CONTEXT_S;
}

/**
 * @typedef {import("./state.js").Segment} Segment
 * @typedef {{ index: number, start: number, end: number, text?: string }} Word
 */

export class Panel {
  /**
   * @param {{
   *   container: HTMLElement, state: import("./state.js").AnnotationState, labels: import("./labels.js").Labels,
   *   kind: string, words: Word[], project: any, readOnly: boolean,
   *   edit: <T>(fn: () => T) => T | undefined, seek: (t: number, until?: number | null) => void,
   *   onSubmit: () => unknown, onFill: () => unknown,
   * }} options
   */
  constructor({ container, state, labels, kind, words, project, readOnly, edit, seek, onSubmit, onFill }) {
    this.container = container;
    this.state = state;
    this.labels = labels;
    this.kind = kind;
    this.words = words;
    this.project = project;
    this.readOnly = readOnly;
    this.edit = edit; // (fn) => runs fn, reports EditError messages
    this.seek = seek;
    this.onSubmit = onSubmit;
    this.onFill = onFill;
    this.intensityHint = null;
    this.root = h("div", { className: "panel-inner" });
    this.segBox = h("section", { className: "panel-segment", id: "segment-panel" });
    this.listBox = h("section", { className: "panel-list" });
    this.submitBox = h("section", { className: "panel-submit" });
    this.root.append(this.segBox, this.listBox, this.submitBox);
    container.append(this.root);
    this._buildSubmit();
    state.addEventListener("change", () => this.render());
    state.addEventListener("select", () => this.render());
    this.render();
  }

  /** @param {Segment} s */
  needsKeywords(s) {
    const from = this.project.keywords_required_from_level;
    return this.kind === "semantic" && from != null && s.level != null && s.level >= from && !s.keywords.length;
  }

  /** @param {Segment} s */
  describe(s) {
    if (!s) return "";
    const label = this.kind === "emotion" ? this.labels.emotionName(s.emotion) : this.labels.levelName(s.level);
    return `${formatTime(s.start)}–${formatTime(s.end)} (${label})`;
  }

  render() {
    this._renderSegment();
    this._renderList();
  }

  // --- the selected segment ----------------------------------------------------------------

  _renderSegment() {
    const s = this.state.selected;
    const box = this.segBox;
    box.replaceChildren();
    if (!s) {
      box.append(
        h("h2", {}, "No segment selected"),
        h(
          "p",
          { className: "hint" },
          this.readOnly
            ? "Read-only. Click a segment or press n / p to look at it."
            : "Press a to mark a start and Shift+A to mark the end (also while playing), or drag on the segment row. n / p select segments. ? lists every key.",
        ),
      );
      return;
    }
    const index = this.state.indexOf(s.id) + 1;
    box.append(
      h(
        "h2",
        {},
        `Segment ${index} of ${this.state.size}`,
        h("span", { className: "seg-edge" }, ` · editing the ${this.state.selectedEdge} edge`),
      ),
      this._timeRow(s),
    );
    if (this.kind === "semantic") this._semantic(box, s);
    else this._emotion(box, s);
    if (!this.readOnly) {
      box.append(
        h(
          "div",
          { className: "seg-actions" },
          button("Play (s)", { onclick: () => this.seek(s.start, s.end) }),
          button("Delete (Del)", {
            className: "danger",
            onclick: () => this.edit(() => this.state.remove(s.id)),
          }),
        ),
      );
    }
  }

  /** @param {Segment} s */
  _timeRow(s) {
    const input = (/** @type {"start" | "end"} */ edge) => {
      const field = h("input", {
        type: "number",
        step: "0.001",
        min: "0",
        className: `seg-${edge}`,
        value: s[edge].toFixed(3),
        disabled: this.readOnly,
        "aria-label": `${edge} (s)`,
      });
      field.addEventListener("change", () => {
        const value = Number(field.value);
        if (!Number.isFinite(value)) return;
        this.edit(() => this.state.update(s.id, { [edge]: value }, { label: `set ${edge}` }));
      });
      field.addEventListener("keydown", (e) => {
        if (e.key === "Enter") field.blur();
      });
      return field;
    };
    return h(
      "div",
      { className: "seg-times" },
      h("label", {}, "start ", input("start")),
      h("label", {}, "end ", input("end")),
      h("span", { className: "seg-duration" }, `${(s.end - s.start).toFixed(3)} s`),
    );
  }

  /**
   * @param {HTMLElement} box
   * @param {Segment} s
   */
  _semantic(box, s) {
    const related = h(
      "fieldset",
      { className: "seg-related" },
      h("legend", {}, "Semantically related to the speech? ", h("kbd", {}, "r")),
      .../** @type {[boolean, string][]} */ ([
        [true, "Yes"],
        [false, "No"],
      ]).map(([value, text]) =>
        button(text, {
          className: "choice",
          "aria-pressed": String(s.related === value),
          disabled: this.readOnly,
          dataset: { related: String(value) },
          onclick: () => this.edit(() => this.state.update(s.id, { related: value }, { label: "related" })),
        }),
      ),
    );
    box.append(related);

    const current = this.labels.level(s.level);
    const grid = h("table", { className: "seg-levels" });
    const head = h(
      "tr",
      {},
      h("th", {}, ""),
      ...this.labels.intensities.map((i, n) => h("th", {}, `${i} `, h("kbd", {}, String(n + 1)))),
    );
    grid.append(head);
    const levelButton = (/** @type {number | null} */ level, /** @type {string} */ keyHint) => {
      const l = this.labels.level(level);
      if (!l) return h("td");
      return h(
        "td",
        {},
        button(l.label, {
          className: "level",
          title: `level ${level} (score ${(level / 10).toFixed(1)})${keyHint ? ` — keys ${keyHint}` : ""}`,
          "aria-pressed": String(s.level === level),
          disabled: this.readOnly,
          dataset: { level: String(level) },
          onclick: () => this.edit(() => this.state.update(s.id, { level }, { label: "level" })),
        }),
      );
    };
    const none = this.labels.levelFor("none");
    const beat = this.labels.levelFor("beat");
    const wide = (/** @type {HTMLElement & { colSpan?: number }} */ cell) => {
      cell.colSpan = 3;
      return cell;
    };
    grid.append(
      h("tr", {}, h("th", {}, "none ", h("kbd", {}, "0")), wide(levelButton(none, "0"))),
      h("tr", {}, h("th", {}, "beat ", h("kbd", {}, "b")), wide(levelButton(beat, "b"))),
    );
    /** @type {Record<string, string>} */
    const typeKey = { deictic: "d", iconic: "i", metaphoric: "m" };
    for (const type of this.labels.gradedTypes) {
      grid.append(
        h(
          "tr",
          {},
          h("th", {}, `${type} `, h("kbd", {}, typeKey[type])),
          ...this.labels.intensities.map((intensity, n) =>
            levelButton(this.labels.levelFor(type, intensity), `${typeKey[type]} ${n + 1}`),
          ),
        ),
      );
    }
    box.append(
      h(
        "div",
        { className: "seg-level" },
        h(
          "p",
          { className: "level-now" },
          "Level: ",
          h("strong", { id: "level-now" }, current ? `${current.level} · ${current.label}` : "not set"),
          this.intensityHint ? h("span", { className: "hint" }, ` (next type: ${this.intensityHint})`) : null,
        ),
        grid,
      ),
    );

    const flags = h(
      "fieldset",
      { className: "seg-flags" },
      h("legend", {}, "Flag ", h("kbd", {}, "f")),
      ...["", ...this.labels.flags].map((flag) =>
        button(flag || "none", {
          className: "choice",
          "aria-pressed": String(s.flag === flag),
          disabled: this.readOnly,
          dataset: { flag },
          onclick: () => this.edit(() => this.state.update(s.id, { flag }, { label: "flag" })),
        }),
      ),
    );
    box.append(flags);
    box.append(this._keywords(s));
  }

  /** @param {Segment} s */
  _keywords(s) {
    const chosen = new Set(s.keywords);
    const near = this.words.filter((w) => keywordOffered(w, s));
    const chips = near.map((w) => {
      const inside = w.end > s.start && w.start < s.end;
      return button(w.text, {
        className: `chip${inside ? " inside" : " context"}`,
        "aria-pressed": String(chosen.has(w.index)),
        title: `${formatTime(w.start)}–${formatTime(w.end)}${inside ? "" : " (outside the segment)"}`,
        disabled: this.readOnly,
        dataset: { index: String(w.index) },
        onclick: () => this.toggleKeyword(s.id, w.index),
      });
    });
    // Keywords chosen earlier that are no longer near (the segment moved) stay visible.
    for (const index of chosen) {
      if (near.some((w) => w.index === index)) continue;
      const w = this.words.find((x) => x.index === index);
      chips.push(
        button(w ? w.text : `#${index}`, {
          className: "chip far",
          "aria-pressed": "true",
          disabled: this.readOnly,
          dataset: { index: String(index) },
          onclick: () => this.toggleKeyword(s.id, index),
        }),
      );
    }
    const warn = this.needsKeywords(s)
      ? h(
          "p",
          { className: "badge warn", id: "keyword-warning" },
          `⚠ Keywords are required from level ${this.project.keywords_required_from_level}: click the words the gesture depicts.`,
        )
      : null;
    const unrelatedHigh =
      s.related === false && s.level != null && s.level > 1
        ? h("p", { className: "badge warn" }, "⚠ Unrelated gestures should have level ≤ 1.")
        : null;
    return h(
      "div",
      { className: "seg-keywords" },
      h(
        "h3",
        {},
        `Keywords (${chosen.size})`,
        h("span", { className: "hint" }, ` — words within ±${KEYWORD_CONTEXT_S} s; k toggles the word at the playhead`),
      ),
      warn,
      unrelatedHigh,
      h(
        "div",
        { className: "chips", id: "keyword-chips" },
        chips.length ? chips : h("span", { className: "hint" }, "No words near this segment."),
      ),
    );
  }

  /**
   * @param {string} id
   * @param {number} index
   */
  toggleKeyword(id, index) {
    const s = this.state.get(id);
    if (!s) return;
    const set = new Set(s.keywords);
    if (set.has(index)) set.delete(index);
    else set.add(index);
    this.edit(() => this.state.update(id, { keywords: [...set] }, { label: "keyword" }));
  }

  /**
   * @param {HTMLElement} box
   * @param {Segment} s
   */
  _emotion(box, s) {
    box.append(
      h(
        "div",
        { className: "seg-emotions" },
        ...this.labels.emotions.map((e) =>
          button(h("span", {}, h("kbd", {}, String(e.id)), ` ${e.name}`), {
            className: "choice emotion",
            style: `--swatch: ${this.labels.emotionColour(e.id)}`,
            "aria-pressed": String(s.emotion === e.id),
            disabled: this.readOnly,
            dataset: { emotion: String(e.id) },
            onclick: () => this.edit(() => this.state.update(s.id, { emotion: e.id }, { label: "emotion" })),
          }),
        ),
      ),
    );
  }

  // --- the list ----------------------------------------------------------------------------

  _renderList() {
    const list = this.state.sorted();
    const box = this.listBox;
    box.replaceChildren();
    const header = h("h3", {}, `Segments (${list.length})`);
    if (this.kind === "emotion" && !this.readOnly) {
      header.append(
        " ",
        button("Fill the rest as neutral", { className: "small", id: "fill-neutral", onclick: () => this.onFill() }),
      );
    }
    box.append(header);
    const table = h("table", { className: "seg-list", id: "segment-list" });
    list.forEach((/** @type {Segment} */ s, /** @type {number} */ i) => {
      const label = this.kind === "emotion" ? this.labels.emotionName(s.emotion) : this.labels.levelName(s.level);
      const colour = this.kind === "emotion" ? this.labels.emotionColour(s.emotion) : this.labels.levelColour(s.level);
      const row = h(
        "tr",
        {
          className: s.id === this.state.selectedId ? "selected" : "",
          dataset: { id: s.id },
          onclick: () => {
            this.state.select(s.id, "start");
            this.seek(s.start);
          },
        },
        h("td", { className: "n" }, String(i + 1)),
        h("td", { className: "t" }, `${formatTime(s.start)}–${formatTime(s.end)}`),
        h("td", {}, h("span", { className: "swatch", style: `background:${colour}` }), ` ${label}`),
        h(
          "td",
          { className: "k" },
          this.kind === "semantic" && s.keywords.length ? `${s.keywords.length} kw` : "",
          this.needsKeywords(s) ? h("span", { className: "warn", title: "keywords required" }, " ⚠") : "",
        ),
      );
      table.append(row);
    });
    box.append(list.length ? table : h("p", { className: "hint" }, "No segments yet."));
    const selectedRow = table.querySelector("tr.selected");
    if (selectedRow) selectedRow.scrollIntoView({ block: "nearest" });
  }

  // --- submit ------------------------------------------------------------------------------

  _buildSubmit() {
    this.submitButton = button("Submit", {
      className: "primary",
      id: "submit",
      disabled: this.readOnly,
      onclick: () => this.onSubmit(),
    });
    this.problemsBox = h("div", { className: "problems", id: "problems" });
    this.submitBox.append(this.submitButton, this.problemsBox);
  }

  /**
   * @param {any[]} problems
   * @param {string} [message]
   */
  showProblems(problems, message = "") {
    this.problemsBox.replaceChildren();
    if (!problems.length && !message) return;
    if (message) this.problemsBox.append(h("p", { className: "error" }, message));
    const ul = h("ul");
    for (const p of problems) {
      const s = this.state.get(p.segment);
      ul.append(
        h(
          "li",
          {
            onclick: () => {
              if (!s) return;
              this.state.select(s.id, "start");
              this.seek(s.start);
            },
          },
          s ? `${this.describe(s)}: ` : "",
          p.problem,
        ),
      );
    }
    if (problems.length) this.problemsBox.append(ul);
  }
}
