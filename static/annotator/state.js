// @ts-check
// The annotation state of one assignment: the rater's segments by uuid, the selection, and an
// undo/redo history. Pure module (no DOM beyond EventTarget), tested with node --test.
//
// A segment's *content* is what the rater edits: {id, start, end, related, level, flag,
// keywords, emotion}. Server versions live in the autosave queue, not here, so that undo
// restores content without rewinding versions.
//
// History entries are lists of {id, before, after} (content snapshots, null = absent), so
// multi-segment edits (fill the gaps) undo in one step. Events: "change" {ids, source} where
// source is "edit" | "undo" | "redo" (rater changes: the autosave sends them), "server" (a
// version adopted from the server), "restore" (unsent edits found in local storage; sent
// again) or "load"; "select" {id, edge}.

/**
 * A segment's content as the state keeps it (normalised and frozen).
 * @typedef {Readonly<{
 *   id: string, start: number, end: number, related: boolean | null, level: number | null,
 *   flag: string, keywords: readonly number[], emotion: number | null,
 * }>} Segment
 * @typedef {"start" | "end"} Edge
 * @typedef {{ id: string, before: Segment | null, after: Segment | null }} Change
 * @typedef {{ label: string, changes: Change[] }} HistoryEntry
 */

export const HISTORY_LIMIT = 200;
const FIELDS = ["start", "end", "related", "level", "flag", "keywords", "emotion"];

/**
 * Return t rounded to the millisecond.
 * @param {number} t
 */
export function roundMs(t) {
  return Math.round(t * 1000) / 1000;
}

/**
 * A normalised, frozen copy of a segment's content (times to the ms, keywords sorted).
 * @param {Record<string, any>} segment
 * @returns {Segment}
 */
export function normalise(segment) {
  const keywords = Array.isArray(segment.keywords)
    ? [...new Set(segment.keywords.map(Number))].sort((a, b) => a - b)
    : [];
  return Object.freeze({
    id: String(segment.id),
    start: roundMs(Number(segment.start)),
    end: roundMs(Number(segment.end)),
    related: segment.related ?? null,
    level: segment.level ?? null,
    flag: segment.flag ?? "",
    keywords: Object.freeze(keywords),
    emotion: segment.emotion ?? null,
  });
}

/**
 * Return whether two contents (null = absent) are the same once normalised.
 * @param {Record<string, any> | null | undefined} a
 * @param {Record<string, any> | null | undefined} b
 */
export function sameContent(a, b) {
  if (a == null || b == null) return a == null && b == null;
  const x = normalise(a);
  const y = normalise(b);
  return FIELDS.every((f) =>
    f === "keywords"
      ? x.keywords.length === y.keywords.length && x.keywords.every((k, i) => k === y.keywords[i])
      : x[/** @type {keyof Segment} */ (f)] === y[/** @type {keyof Segment} */ (f)],
  );
}

/**
 * The fields where `after` differs from `before` (both content objects).
 * @param {Record<string, any> | null} before
 * @param {Record<string, any> | null} after
 * @returns {string[]}
 */
export function changedFields(before, after) {
  if (!before || !after) return FIELDS.slice();
  return FIELDS.filter((f) => !sameContent({ ...before, [f]: after[f] }, before));
}

function newId() {
  if (globalThis.crypto?.randomUUID) return globalThis.crypto.randomUUID();
  // RFC 4122 v4 from getRandomValues (older browsers without randomUUID).
  const b = globalThis.crypto.getRandomValues(new Uint8Array(16));
  b[6] = (b[6] & 0x0f) | 0x40;
  b[8] = (b[8] & 0x3f) | 0x80;
  const h = [...b].map((x) => x.toString(16).padStart(2, "0")).join("");
  return `${h.slice(0, 8)}-${h.slice(8, 12)}-${h.slice(12, 16)}-${h.slice(16, 20)}-${h.slice(20)}`;
}

export class EditError extends Error {}

export class AnnotationState extends EventTarget {
  /**
   * @param {{ kind?: string, duration?: number, allowOverlaps?: boolean, minLength?: number, historyLimit?: number, makeId?: () => string }} [options]
   */
  constructor({
    kind = "semantic",
    duration,
    allowOverlaps = false,
    minLength = 0.001,
    historyLimit = HISTORY_LIMIT,
    makeId = newId,
  } = {}) {
    super();
    this.kind = kind;
    this.duration = duration;
    this.allowOverlaps = allowOverlaps;
    this.minLength = Math.max(0.001, minLength);
    this.historyLimit = historyLimit;
    this.makeId = makeId;
    /** @type {Map<string, Segment>} */
    this.segments = new Map();
    /** @type {HistoryEntry[]} */
    this.undoStack = [];
    /** @type {HistoryEntry[]} */
    this.redoStack = [];
    /** @type {string | null} */
    this.selectedId = null;
    /** @type {Edge} */
    this.selectedEdge = "start";
    this._sorted = null;
    this._batch = null;
  }

  // --- reading -----------------------------------------------------------------------------

  /**
   * @param {string | null} id
   * @returns {Segment | null}
   */
  get(id) {
    return this.segments.get(id) ?? null;
  }

  get size() {
    return this.segments.size;
  }

  /**
   * Segments sorted by start, then end (cached until the next change).
   * @returns {Segment[]}
   */
  sorted() {
    if (!this._sorted) {
      this._sorted = [...this.segments.values()].sort(
        (a, b) => a.start - b.start || a.end - b.end || (a.id < b.id ? -1 : 1),
      );
    }
    return this._sorted;
  }

  /** @param {string | null} id */
  indexOf(id) {
    return this.sorted().findIndex((s) => s.id === id);
  }

  get selected() {
    return this.get(this.selectedId);
  }

  /**
   * The segment under time t (the latest-starting one when several overlap).
   * @param {number} t
   * @returns {Segment | null}
   */
  segmentAt(t) {
    let found = null;
    for (const s of this.sorted()) {
      if (s.start > t) break;
      if (t <= s.end) found = s;
    }
    return found;
  }

  /**
   * Segments other than `exceptId` that overlap [start, end] by more than touching.
   * @param {number} start
   * @param {number} end
   * @param {string | null} [exceptId]
   */
  overlapping(start, end, exceptId = null) {
    return this.sorted().filter((s) => s.id !== exceptId && s.start < end && start < s.end);
  }

  /**
   * The range an edge of a segment may move in: not past the other edge (keeping minLength)
   * and, when overlaps are not allowed, not across the neighbours (edges may touch).
   * @param {string} id
   * @param {Edge} edge
   * @returns {[number, number] | null}
   */
  edgeLimits(id, edge) {
    const s = this.get(id);
    if (!s) return null;
    let lo = 0;
    let hi = this.duration;
    if (edge === "start") hi = s.end - this.minLength;
    else lo = s.start + this.minLength;
    if (!this.allowOverlaps) {
      for (const o of this.segments.values()) {
        if (o.id === id) continue;
        if (edge === "start" && o.end <= s.start + 1e-9) lo = Math.max(lo, o.end);
        if (edge === "end" && o.start >= s.end - 1e-9) hi = Math.min(hi, o.start);
      }
    }
    return [roundMs(lo), roundMs(hi)];
  }

  /**
   * Free stretches of [0, duration] not covered by any segment, at least minLength long.
   * @returns {[number, number][]}
   */
  gaps() {
    /** @type {[number, number][]} */
    const out = [];
    let t = 0;
    for (const s of this.sorted()) {
      if (s.start - t >= this.minLength) out.push([roundMs(t), roundMs(s.start)]);
      t = Math.max(t, s.end);
    }
    if (this.duration - t >= this.minLength) out.push([roundMs(t), roundMs(this.duration)]);
    return out;
  }

  /**
   * Clip a wanted [start, end] to the free gap that holds `start` (no-overlap projects), so that
   * "mark start … mark end" over a neighbour still gives a valid segment. Returns null when
   * nothing of at least minLength is left.
   * @param {number} start
   * @param {number} end
   * @returns {[number, number] | null}
   */
  fitRange(start, end) {
    let a = Math.max(0, Math.min(start, end));
    let b = Math.min(this.duration, Math.max(start, end));
    if (!this.allowOverlaps) {
      for (const s of this.sorted()) {
        if (s.start <= a && a < s.end) a = s.end; // starts inside a segment: begin after it
      }
      for (const s of this.sorted()) {
        if (s.start >= a && s.start < b) b = s.start;
      }
    }
    a = roundMs(a);
    b = roundMs(b);
    return b - a >= this.minLength - 1e-9 ? [a, b] : null;
  }

  // --- editing -----------------------------------------------------------------------------

  /** @param {Segment} content */
  _check(content) {
    if (!(content.start >= 0 && content.end <= this.duration + 1e-9)) {
      throw new EditError("The segment must lie inside the take.");
    }
    if (content.end - content.start < this.minLength - 1e-9) {
      throw new EditError("The segment is too short.");
    }
    if (!this.allowOverlaps) {
      const other = this.overlapping(content.start, content.end, content.id)[0];
      if (other) throw new EditError("Segments may not overlap in this project.");
    }
  }

  /**
   * @param {string} id
   * @param {Segment | null} content
   */
  _set(id, content) {
    if (content) this.segments.set(id, content);
    else this.segments.delete(id);
    this._sorted = null;
  }

  /**
   * @param {string} label
   * @param {Change[]} changes
   */
  _record(label, changes) {
    if (!changes.length) return;
    if (this._batch) {
      this._batch.changes.push(...changes);
      return;
    }
    this.undoStack.push({ label, changes });
    if (this.undoStack.length > this.historyLimit) this.undoStack.shift();
    this.redoStack = [];
    this._emitChange(
      changes.map((c) => c.id),
      "edit",
    );
  }

  /**
   * @param {string[]} ids
   * @param {"edit" | "undo" | "redo" | "server" | "restore" | "load"} source
   */
  _emitChange(ids, source) {
    this.dispatchEvent(Object.assign(new Event("change"), { detail: { ids: [...new Set(ids)], source } }));
  }

  /**
   * Group several edits into one undo step (and one change event).
   * @template T
   * @param {string} label
   * @param {() => T} fn
   * @returns {T}
   */
  transaction(label, fn) {
    if (this._batch) return fn();
    this._batch = { label, changes: [] };
    try {
      const result = fn();
      const { changes } = this._batch;
      this._batch = null;
      this._record(label, changes);
      return result;
    } catch (error) {
      const { changes } = this._batch;
      this._batch = null;
      for (const c of changes.reverse()) this._set(c.id, c.before);
      throw error;
    }
  }

  /**
   * Add a segment (one history step) and return its id.
   * @param {Record<string, any>} fields
   * @param {{ label?: string, select?: boolean }} [options]
   * @returns {string}
   */
  create(fields, { label = "create segment", select = true } = {}) {
    const id = fields.id ?? this.makeId();
    if (this.segments.has(id)) throw new EditError("A segment with this id exists.");
    const content = normalise({
      related: null,
      level: null,
      flag: "",
      keywords: [],
      emotion: null,
      ...fields,
      id,
    });
    this._check(content);
    this._set(id, content);
    this._record(label, [{ id, before: null, after: content }]);
    if (select) this.select(id);
    return id;
  }

  /**
   * Change a segment's fields (one history step); return false when nothing changed.
   * @param {string} id
   * @param {Record<string, any>} patch
   * @param {{ label?: string }} [options]
   */
  update(id, patch, { label = "edit segment" } = {}) {
    const before = this.get(id);
    if (!before) throw new EditError("No such segment.");
    const after = normalise({ ...before, ...patch, id });
    if (sameContent(before, after)) return false;
    if (after.start !== before.start || after.end !== before.end) this._check(after);
    this._set(id, after);
    this._record(label, [{ id, before, after }]);
    return true;
  }

  /**
   * Delete a segment (one history step); return false when there was none.
   * @param {string} id
   * @param {{ label?: string }} [options]
   */
  remove(id, { label = "delete segment" } = {}) {
    const before = this.get(id);
    if (!before) return false;
    const order = this.indexOf(id);
    this._set(id, null);
    this._record(label, [{ id, before, after: null }]);
    if (this.selectedId === id) {
      const list = this.sorted();
      const next = list[Math.min(order, list.length - 1)];
      this.select(next ? next.id : null);
    }
    return true;
  }

  /**
   * @param {HistoryEntry} entry
   * @param {"undo" | "redo"} direction
   */
  _replay(entry, direction) {
    const changes = direction === "undo" ? [...entry.changes].reverse() : entry.changes;
    for (const c of changes) {
      const target = direction === "undo" ? c.before : c.after;
      this._set(c.id, target);
    }
    this._emitChange(
      entry.changes.map((c) => c.id),
      direction,
    );
    const visible = changes.map((c) => c.id).find((id) => this.segments.has(id));
    this.select(visible ?? (this.segments.has(this.selectedId) ? this.selectedId : null));
  }

  get canUndo() {
    return this.undoStack.length > 0;
  }

  get canRedo() {
    return this.redoStack.length > 0;
  }

  undo() {
    const entry = this.undoStack.pop();
    if (!entry) return null;
    this.redoStack.push(entry);
    this._replay(entry, "undo");
    return entry.label;
  }

  redo() {
    const entry = this.redoStack.pop();
    if (!entry) return null;
    this.undoStack.push(entry);
    this._replay(entry, "redo");
    return entry.label;
  }

  // --- outside the history -----------------------------------------------------------------

  /**
   * Replace everything with the server's segments (page load); clears the history.
   * @param {Record<string, any>[]} segments
   */
  load(segments) {
    this.segments.clear();
    for (const s of segments) this.segments.set(String(s.id), normalise(s));
    this._sorted = null;
    this.undoStack = [];
    this.redoStack = [];
    this._emitChange([...this.segments.keys()], "load");
  }

  /**
   * Put a segment's content (or its absence) in place without a history step: a version adopted
   * from the server ("server") or an unsent edit restored from storage ("restore").
   * @param {string} id
   * @param {Record<string, any> | null} content
   * @param {"server" | "restore"} [source]
   */
  adopt(id, content, source = "server") {
    this._set(id, content ? normalise({ ...content, id }) : null);
    if (!content && this.selectedId === id) this.selectedId = null;
    this._emitChange([id], source);
  }

  // --- selection ---------------------------------------------------------------------------

  /**
   * @param {string | null} id
   * @param {Edge | null} [edge]
   */
  select(id, edge = null) {
    const nextId = id && this.segments.has(id) ? id : null;
    const nextEdge = edge ?? (nextId === this.selectedId ? this.selectedEdge : "start");
    if (nextId === this.selectedId && nextEdge === this.selectedEdge) return;
    this.selectedId = nextId;
    this.selectedEdge = nextEdge;
    this.dispatchEvent(Object.assign(new Event("select"), { detail: { id: nextId, edge: nextEdge } }));
  }

  toggleEdge() {
    if (this.selectedId) this.select(this.selectedId, this.selectedEdge === "start" ? "end" : "start");
  }

  /**
   * Select the segment after (+1) or before (-1) time t / the selection.
   * @param {1 | -1} direction
   * @param {number} t
   * @returns {Segment | null}
   */
  step(direction, t) {
    const list = this.sorted();
    if (!list.length) return null;
    const current = this.indexOf(this.selectedId);
    let target;
    if (current >= 0) target = list[current + direction];
    // Nothing selected: the segment starting at the playhead or after it.
    else if (direction > 0) target = list.find((s) => s.start >= t - 1e-6) ?? null;
    else target = [...list].reverse().find((s) => s.start < t - 1e-6) ?? null;
    if (target) this.select(target.id, "start");
    return target ?? null;
  }
}
