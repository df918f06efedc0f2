// @ts-check
// The autosave queue. Every rater change marks its segment dirty; `delayMs` (1 s) after the
// queue PUTs or DELETEs it with the version the edit was based on (base_version), one request
// at a time. Nothing is dropped:
//  - unsent edits are written to localStorage at once (keyed by assignment), so a reload or a
//    crash restores them and sends them again (a lost response is safe: the server answers a
//    repeated write idempotently);
//  - network errors, 5xx and an expired login are retried with exponential backoff (never
//    sooner than a 503's Retry-After: the server's database was busy and wrote nothing);
//  - a 409 conflict adopts the server's version in the page AND keeps the local one in
//    `conflicts` (also stored) until the rater re-applies or discards it;
//  - a 422 keeps the edit, marked rejected with the server's message, until it is changed.
// Pure module apart from the injected api / storage / timers: tested with node --test.

import { ApiError } from "./api.js";
import { changedFields, normalise, sameContent } from "./state.js";

const STORAGE_VERSION = 1;

/**
 * @typedef {import("./state.js").Segment} Segment
 * @typedef {{ base_version: number, base: Segment | null, local: Segment | null, at: number }} PendingEntry
 * @typedef {{ id: string, base: Segment | null, local: Segment | null, server: Segment | null, at: number }} Conflict
 * @typedef {{ v: number, pending: Record<string, PendingEntry>, conflicts: Record<string, Conflict> }} Stored
 */

/**
 * Return the local-storage key of an assignment's unsent changes.
 * @param {number | string} assignmentId
 */
export function storageKey(assignmentId) {
  return `gesturelab:unsent:${assignmentId}`;
}

/**
 * @param {Segment} content
 * @param {number} baseVersion
 */
function toWrite(content, baseVersion) {
  return {
    base_version: baseVersion,
    start: content.start,
    end: content.end,
    related: content.related,
    level: content.level,
    flag: content.flag,
    keywords: [...content.keywords],
    emotion: content.emotion,
  };
}

export class Autosave extends EventTarget {
  /**
   * @param {{
   *   state: import("./state.js").AnnotationState, api: import("./api.js").Api, assignmentId: number,
   *   storage?: Storage | null, delayMs?: number, backoffMs?: number, maxBackoffMs?: number,
   *   timers?: any, random?: () => number, readOnly?: boolean,
   * }} options
   */
  constructor({
    state,
    api,
    assignmentId,
    storage = globalThis.localStorage ?? null,
    delayMs = 1000,
    backoffMs = 1000,
    maxBackoffMs = 10000,
    timers = globalThis,
    random = Math.random,
    readOnly = false,
  }) {
    super();
    this.state = state;
    this.api = api;
    this.assignmentId = assignmentId;
    this.storage = storage;
    this.key = storageKey(assignmentId);
    this.delayMs = delayMs;
    this.backoffMs = backoffMs;
    this.maxBackoffMs = maxBackoffMs;
    this.timers = timers;
    this.random = random;
    this.readOnly = readOnly;

    /** @type {Map<string, number>} id → the server's version (0: never on the server) */
    this.versions = new Map();
    /** @type {Map<string, Segment | null>} id → the content the server holds (null: deleted / absent) */
    this.acked = new Map();
    /** @type {Set<string>} */
    this.dirty = new Set();
    /** @type {Map<string, { message: string, details: any }>} */
    this.rejected = new Map();
    /** @type {Map<string, Conflict>} */
    this.conflicts = new Map();
    this.inflight = null;
    this.failures = 0;
    this.lastError = null;
    this.fatal = null;
    this._timer = null;
    this._retryTimer = null;
    this._pumping = null;
    this._onChange = (/** @type {Event} */ event) => {
      const { ids, source } = /** @type {CustomEvent} */ (event).detail;
      if (source === "edit" || source === "undo" || source === "redo") this.markDirty(ids);
    };
  }

  // --- start-up ----------------------------------------------------------------------------

  /**
   * Take the server's segments as the acknowledged state, then restore what local storage
   * kept from an earlier page (resend it, or record a conflict when the server moved on).
   * Returns {restored, conflicts}.
   * @param {Record<string, any>[]} serverSegments
   */
  start(serverSegments) {
    for (const s of serverSegments) {
      const id = String(s.id);
      this.versions.set(id, s.version);
      this.acked.set(id, normalise(s));
    }
    this.state.addEventListener("change", this._onChange);
    const result = this.readOnly ? { restored: 0, conflicts: 0 } : this._restore();
    this._emitStatus();
    if (this.dirty.size) this._schedule(0);
    return result;
  }

  _restore() {
    const stored = this._read();
    let restored = 0;
    for (const [id, entry] of Object.entries(stored.pending)) {
      const server = this.acked.get(id) ?? null;
      const local = entry.local ? normalise(entry.local) : null;
      if (sameContent(local, server)) continue; // it reached the server before the page went
      const baseVersion = entry.base_version ?? 0;
      const unchanged = server ? this.versions.get(id) === baseVersion : baseVersion === 0; // never created on the server
      if (unchanged) {
        if (!this.versions.has(id)) this.versions.set(id, 0);
        this.state.adopt(id, local, "restore");
        this.dirty.add(id);
        restored += 1;
      } else {
        this.conflicts.set(id, {
          id,
          base: entry.base ? normalise(entry.base) : null,
          local,
          server,
          at: entry.at ?? Date.now(),
        });
      }
    }
    for (const [id, c] of Object.entries(stored.conflicts)) {
      if (this.conflicts.has(id)) continue;
      const server = this.acked.get(id) ?? null;
      const local = c.local ? normalise(c.local) : null;
      if (sameContent(local, server)) continue;
      this.conflicts.set(id, { ...c, local, server, base: c.base ? normalise(c.base) : null });
    }
    this._write(() => {
      /** @type {Stored} */
      const fresh = { v: STORAGE_VERSION, pending: {}, conflicts: {} };
      for (const id of this.dirty) fresh.pending[id] = this._entry(id);
      for (const [id, c] of this.conflicts) fresh.conflicts[id] = c;
      return fresh;
    });
    for (const c of this.conflicts.values()) this._emit("conflict", { conflict: c });
    return { restored, conflicts: this.conflicts.size };
  }

  // --- the queue ---------------------------------------------------------------------------

  /** @param {Iterable<string>} ids */
  markDirty(ids) {
    if (this.readOnly) return;
    for (const id of ids) {
      this.dirty.add(id);
      this.rejected.delete(id);
      this._persist(id);
    }
    this._schedule(this.delayMs);
    this._emitStatus();
  }

  /** @param {number} delay */
  _schedule(delay) {
    if (this._timer || this._retryTimer || this._pumping || this.fatal) return;
    this._timer = this.timers.setTimeout(() => {
      this._timer = null;
      this._pump();
    }, delay);
  }

  /** Send everything now (e.g. before submitting); resolves when the queue is idle. */
  async flush() {
    if (this._timer) {
      this.timers.clearTimeout(this._timer);
      this._timer = null;
    }
    if (this._retryTimer) {
      this.timers.clearTimeout(this._retryTimer);
      this._retryTimer = null;
    }
    await this._pump();
    return this.pendingCount() === 0;
  }

  /** Try again at once (the browser says it is back online). */
  retryNow() {
    if (this._retryTimer) {
      this.timers.clearTimeout(this._retryTimer);
      this._retryTimer = null;
      this._pump();
    }
  }

  _pump() {
    if (this._pumping) return this._pumping;
    if (this.fatal || this.readOnly) return Promise.resolve();
    this._pumping = this._run().finally(() => {
      this._pumping = null;
      this._emitStatus();
      // Edits made while the last request was in flight were queued without a timer.
      if (this.dirty.size && !this._retryTimer && !this.fatal) this._schedule(this.delayMs);
    });
    return this._pumping;
  }

  async _run() {
    while (this.dirty.size && !this.fatal) {
      const id = this.dirty.values().next().value;
      this.dirty.delete(id);
      const local = this.state.get(id);
      const acked = this.acked.get(id) ?? null;
      const base = this.versions.get(id) ?? 0;
      if (sameContent(local, acked)) {
        this._settle(id, local); // undone back to what the server has: nothing to send
        continue;
      }
      this.inflight = id;
      this._emitStatus();
      try {
        if (local) {
          const saved = await this.api.putSegment(this.assignmentId, id, toWrite(local, base));
          this.versions.set(id, saved.version);
          this.acked.set(id, normalise({ ...saved, id }));
        } else {
          const gone = await this.api.deleteSegment(this.assignmentId, id, base);
          this.versions.set(id, gone?.version ?? base + 1);
          this.acked.set(id, null);
        }
        this.failures = 0;
        this.lastError = null;
        this.inflight = null;
        this._settle(id, local);
        this._emit("saved", { id });
      } catch (caught) {
        this.inflight = null;
        const error =
          caught instanceof ApiError ? caught : new ApiError({ status: 0, code: "network", message: String(caught) });
        this.lastError = error;
        if (error.retryable) {
          this.dirty.add(id);
          this._persist(id);
          this.failures += 1;
          this._retryLater();
          return;
        }
        if (error.status === 409 && error.code !== "lease_lost") {
          this._conflict(id, local, error.details?.current ?? null, acked);
        } else if (error.status === 422) {
          this.rejected.set(id, { message: error.message, details: error.details });
          this._persist(id);
          this._emit("rejected", { id, error });
        } else if (error.status === 404 && !local) {
          this.acked.set(id, null);
          this._settle(id, local);
        } else {
          // read_only, lease_lost, forbidden…: stop sending; the edits stay stored.
          this.dirty.add(id);
          this._persist(id);
          this.fatal = { code: error.code, message: error.message, status: error.status };
          this._emit("fatal", { error });
          return;
        }
      }
    }
  }

  _retryLater() {
    const exp = Math.min(this.maxBackoffMs, this.backoffMs * 2 ** (this.failures - 1));
    const asked = Math.min(this.maxBackoffMs, this.lastError?.retryAfterMs ?? 0);
    const delay = Math.max(asked, Math.round(exp * (0.8 + 0.4 * this.random())));
    this.retryInMs = delay;
    this._retryTimer = this.timers.setTimeout(() => {
      this._retryTimer = null;
      this._pump();
    }, delay);
    this._emitStatus();
  }

  /**
   * @param {string} id
   * @param {Segment | null} sent
   */
  _settle(id, sent) {
    if (!this.dirty.has(id) && !this.rejected.has(id)) {
      this._write((stored) => {
        const entry = stored.pending[id];
        const entryLocal = entry?.local ? normalise(entry.local) : null;
        // Another tab may have stored a newer edit of the same segment: leave that one.
        if (entry && sameContent(entryLocal, sent)) delete stored.pending[id];
        return stored;
      });
    } else {
      this._persist(id);
    }
  }

  /**
   * @param {string} id
   * @param {Segment | null} local
   * @param {any} current the server's segment (null: deleted)
   * @param {Segment | null} base
   */
  _conflict(id, local, current, base) {
    const server = current ? normalise({ ...current, id }) : null;
    if (current) this.versions.set(id, current.version);
    this.acked.set(id, server);
    if (sameContent(local, server)) {
      this._settle(id, local); // the other side made the same change: nothing is lost
      return;
    }
    const conflict = { id, base, local, server, at: Date.now() };
    this.conflicts.set(id, conflict);
    this.dirty.delete(id);
    this.state.adopt(id, server, "server");
    this._write((stored) => {
      delete stored.pending[id];
      stored.conflicts[id] = conflict;
      return stored;
    });
    this._emit("conflict", { conflict });
  }

  // --- resolving conflicts -----------------------------------------------------------------

  /**
   * Re-apply the local version of a conflicting segment on top of the server's: the fields the
   * rater changed (from the version their edit was based on) are applied to the server's
   * current content, as a normal (undoable, autosaved) edit. A segment deleted on the server
   * comes back as a new segment. Returns the id of the segment that now holds the local edit.
   */
  /** @param {string} id */
  reapply(id) {
    const c = this.conflicts.get(id);
    if (!c) return null;
    const server = this.acked.get(id) ?? null;
    let result = id;
    if (!c.local) {
      if (server) this.state.remove(id, { label: "delete segment (re-applied)" });
    } else if (!server) {
      const { id: _old, ...fields } = c.local;
      result = this.state.create(fields, { label: "restore segment (re-applied)" });
    } else {
      if (!this.state.get(id)) this.state.adopt(id, server, "server");
      const fields = c.base ? changedFields(c.base, c.local) : Object.keys(c.local);
      /** @type {Record<string, any>} */
      const patch = {};
      const local = /** @type {Record<string, any>} */ (c.local);
      for (const f of fields) if (f !== "id") patch[f] = local[f];
      this.state.update(id, patch, { label: "re-apply my version" });
    }
    this.discard(id);
    return result;
  }

  /** Drop the local version of a conflict (the server's stays). */
  /** @param {string} id */
  discard(id) {
    if (!this.conflicts.delete(id)) return;
    this._write((stored) => {
      delete stored.conflicts[id];
      return stored;
    });
    this._emitStatus();
  }

  // --- storage -----------------------------------------------------------------------------

  /**
   * @param {string} id
   * @returns {PendingEntry}
   */
  _entry(id) {
    return {
      base_version: this.versions.get(id) ?? 0,
      base: this.acked.get(id) ?? null,
      local: this.state.get(id),
      at: Date.now(),
    };
  }

  /** @param {string} id */
  _persist(id) {
    this._write((stored) => {
      const local = this.state.get(id);
      if (!local && (this.versions.get(id) ?? 0) === 0 && !this.rejected.has(id)) {
        delete stored.pending[id]; // made and deleted before it was ever sent
      } else {
        stored.pending[id] = this._entry(id);
      }
      return stored;
    });
  }

  /** @returns {Stored} */
  _read() {
    /** @type {Stored} */
    const empty = { v: STORAGE_VERSION, pending: {}, conflicts: {} };
    if (!this.storage) return empty;
    try {
      const data = JSON.parse(this.storage.getItem(this.key) || "null");
      if (!data || data.v !== STORAGE_VERSION) return empty;
      return { v: STORAGE_VERSION, pending: data.pending ?? {}, conflicts: data.conflicts ?? {} };
    } catch {
      return empty;
    }
  }

  /** @param {(stored: Stored) => Stored} update */
  _write(update) {
    if (!this.storage || this.readOnly) return;
    const next = update(this._read());
    try {
      if (!Object.keys(next.pending).length && !Object.keys(next.conflicts).length) {
        this.storage.removeItem(this.key);
      } else {
        this.storage.setItem(this.key, JSON.stringify(next));
      }
    } catch (error) {
      this._emit("storage-error", { error });
    }
  }

  // --- status ------------------------------------------------------------------------------

  /** Changes not yet on the server (dirty, in flight, rejected). Conflicts are counted apart. */
  pendingCount() {
    const ids = new Set([...this.dirty, ...this.rejected.keys()]);
    if (this.inflight) ids.add(this.inflight);
    return ids.size;
  }

  /** True while leaving the page would leave something unsent or unresolved. */
  get hasUnsent() {
    return this.pendingCount() > 0 || this.conflicts.size > 0;
  }

  get status() {
    const n = this.pendingCount();
    if (this.readOnly) return { state: "readonly", label: "Read-only", count: 0 };
    if (this.fatal) {
      return { state: "error", label: `Not saving — ${this.fatal.message}`, count: n };
    }
    if (this.conflicts.size) return { state: "conflict", label: "Conflict", count: n };
    if (this.failures > 0 && n > 0) {
      const noun = n === 1 ? "change" : "changes";
      if (this.lastError?.isBusy) {
        return { state: "saving", label: `Saving… server busy, ${n} ${noun} waiting`, count: n };
      }
      const away = this.lastError?.code === "not_authenticated" ? "Logged out" : "Offline";
      return { state: "offline", label: `${away} — ${n} ${noun} waiting`, count: n };
    }
    if (this.inflight || this.dirty.size) return { state: "saving", label: "Saving…", count: n };
    if (this.rejected.size) {
      return { state: "error", label: `Not saved — ${this.rejected.size} rejected`, count: n };
    }
    return { state: "saved", label: "Saved", count: 0 };
  }

  _emitStatus() {
    this._emit("status", this.status);
  }

  /**
   * @param {string} type
   * @param {any} detail
   */
  _emit(type, detail) {
    this.dispatchEvent(Object.assign(new Event(type), { detail }));
  }
}
