// node --test: the autosave queue against a fake server that follows the API contract
// (annotator/api.py, OpenAPI at /api/openapi.json): versions, idempotent retries, 409 with
// details.current.
import assert from "node:assert/strict";
import { test } from "node:test";

import { Api, ApiError } from "../../static/annotator/api.js";
import { Autosave, storageKey } from "../../static/annotator/autosave.js";
import { AnnotationState } from "../../static/annotator/state.js";

class FakeTimers {
  constructor() {
    this.now = 0;
    this.queue = [];
    this.seq = 0;
  }
  setTimeout(fn, ms) {
    const id = ++this.seq;
    this.queue.push({ id, at: this.now + ms, fn });
    return id;
  }
  clearTimeout(id) {
    this.queue = this.queue.filter((t) => t.id !== id);
  }
  async advance(ms) {
    const until = this.now + ms;
    for (;;) {
      this.queue.sort((a, b) => a.at - b.at);
      const next = this.queue[0];
      if (!next || next.at > until) break;
      this.queue.shift();
      this.now = next.at;
      next.fn();
      await settle();
    }
    this.now = until;
    await settle();
  }
}

async function settle() {
  for (let i = 0; i < 20; i += 1) await new Promise((r) => setImmediate(r));
}

class MemoryStorage {
  constructor() {
    this.data = new Map();
  }
  getItem(k) {
    return this.data.has(k) ? this.data.get(k) : null;
  }
  setItem(k, v) {
    this.data.set(k, String(v));
  }
  removeItem(k) {
    this.data.delete(k);
  }
}

const FIELDS = ["start", "end", "related", "level", "flag", "keywords", "emotion"];
const same = (a, b) => FIELDS.every((f) => JSON.stringify(a[f]) === JSON.stringify(b[f]));

class FakeServer {
  constructor() {
    this.rows = new Map(); // id → {id, version, deleted, ...fields}
    this.writes = 0;
    this.down = false;
    this.busy = false; // answer 503 "busy" (the database stayed locked; nothing written)
    this.attempts = 0;
    this.loseResponses = 0; // apply the write, then fail as if the network dropped the answer
  }
  seed(id, fields) {
    this.rows.set(id, { id, version: 1, deleted: false, related: null, level: null, flag: "", keywords: [], emotion: null, ...fields });
  }
  live() {
    return [...this.rows.values()].filter((r) => !r.deleted).map((r) => ({ ...r }));
  }
  api() {
    return {
      putSegment: async (_a, id, body) => this.put(id, body),
      deleteSegment: async (_a, id, base) => this.del(id, base),
    };
  }
  _gate() {
    this.attempts += 1;
    if (this.busy) {
      throw new ApiError({ status: 503, code: "busy", message: "busy", retryAfterMs: 2000 });
    }
    if (this.down) throw new ApiError({ status: 0, code: "network", message: "offline" });
  }
  _answer(value) {
    if (this.loseResponses > 0) {
      this.loseResponses -= 1;
      throw new ApiError({ status: 0, code: "network", message: "response lost" });
    }
    return { ...value };
  }
  put(id, body) {
    this._gate();
    const { base_version: base, ...fields } = body;
    const row = this.rows.get(id);
    if (!row && base === 0) {
      this.writes += 1;
      this.rows.set(id, { id, version: 1, deleted: false, ...fields });
      return this._answer(this.rows.get(id));
    }
    if (row && row.version === base + 1 && same(row, fields) && !row.deleted) return this._answer(row);
    if (row && row.version === base) {
      this.writes += 1;
      Object.assign(row, fields, { version: base + 1, deleted: false });
      return this._answer(row);
    }
    throw new ApiError({ status: 409, code: "conflict", message: "stale", details: { current: row && !row.deleted ? { ...row } : null } });
  }
  del(id, base) {
    this._gate();
    const row = this.rows.get(id);
    if (!row || row.deleted) return this._answer({ id, deleted: true, version: row ? row.version : 0 });
    if (row.version !== base) {
      throw new ApiError({ status: 409, code: "conflict", message: "stale", details: { current: { ...row } } });
    }
    this.writes += 1;
    row.deleted = true;
    row.version += 1;
    return this._answer({ id, deleted: true, version: row.version });
  }
}

let n = 0;
function setup({ server = new FakeServer(), storage = new MemoryStorage(), timers = new FakeTimers() } = {}) {
  const state = new AnnotationState({ duration: 30, makeId: () => `seg${++n}` });
  const segments = server.live();
  state.load(segments);
  const autosave = new Autosave({ state, api: server.api(), assignmentId: 7, storage, timers, random: () => 0.5 });
  const restored = autosave.start(segments);
  return { state, autosave, server, storage, timers, restored };
}

test("a change is sent after 1 s (saved within 2 s), once, and the indicator says Saved", async () => {
  const { state, autosave, server, timers } = setup();
  const id = state.create({ start: 1, end: 2 });
  state.update(id, { level: 3 });
  assert.equal(autosave.status.label, "Saving…");
  await timers.advance(999);
  assert.equal(server.writes, 0);
  await timers.advance(1);
  assert.equal(server.writes, 1);
  assert.equal(server.rows.get(id).level, 3);
  assert.equal(autosave.status.label, "Saved");
  state.update(id, { level: 4 });
  await timers.advance(2000);
  assert.equal(server.rows.get(id).version, 2);
});

test("undo back to the saved content sends nothing; delete sends DELETE with base_version", async () => {
  const server = new FakeServer();
  server.seed("s1", { start: 1, end: 2, level: 1 });
  const { state, timers } = setup({ server });
  state.update("s1", { level: 5 });
  state.undo();
  await timers.advance(2000);
  assert.equal(server.writes, 0);
  state.remove("s1");
  await timers.advance(2000);
  assert.equal(server.rows.get("s1").deleted, true);
  state.undo(); // brings it back: PUT on the deleted row with its current version
  await timers.advance(2000);
  assert.equal(server.rows.get("s1").deleted, false);
  assert.equal(server.rows.get("s1").version, 3);
});

test("offline: retried with backoff, stored locally, saved exactly once when back", async () => {
  const { state, autosave, server, storage, timers } = setup();
  server.down = true;
  const id = state.create({ start: 1, end: 2 });
  state.update(id, { level: 2, keywords: [4] });
  assert.ok(storage.getItem(storageKey(7)).includes(id), "stored before any request");
  await timers.advance(2000);
  assert.equal(autosave.status.state, "offline");
  assert.equal(autosave.status.label, "Offline — 1 change waiting");
  await timers.advance(1000); // 1 s, then 2 s, 4 s …
  await timers.advance(2000);
  assert.ok(autosave.failures >= 3);
  server.down = false;
  await timers.advance(10000);
  assert.equal(autosave.status.label, "Saved");
  assert.equal(server.writes, 1);
  assert.equal(storage.getItem(storageKey(7)), null);
});

test("a lost response is retried and the server's idempotent answer is accepted", async () => {
  const { state, autosave, server, timers } = setup();
  server.loseResponses = 1;
  const id = state.create({ start: 1, end: 2 });
  await timers.advance(1000);
  assert.equal(server.writes, 1);
  assert.equal(autosave.status.state, "offline");
  await timers.advance(2000);
  assert.equal(server.writes, 1, "applied once");
  assert.equal(autosave.status.label, "Saved");
  assert.equal(autosave.versions.get(id), 1);
});

test("a reload restores unsent edits from storage and sends them", async () => {
  const server = new FakeServer();
  server.seed("s1", { start: 1, end: 2 });
  const storage = new MemoryStorage();
  const first = setup({ server, storage });
  server.down = true;
  first.state.update("s1", { level: 7 });
  const fresh = first.state.create({ start: 4, end: 5, level: 1 });
  await first.timers.advance(2000);
  // the page is gone; a new one loads from the server and the same storage
  server.down = false;
  const second = setup({ server, storage });
  assert.deepEqual(second.restored, { restored: 2, conflicts: 0 });
  assert.equal(second.state.get("s1").level, 7);
  await second.timers.advance(0);
  await second.timers.advance(100);
  assert.equal(server.rows.get("s1").level, 7);
  assert.equal(server.rows.get(fresh).level, 1);
  assert.equal(server.writes, 2);
  assert.equal(storage.getItem(storageKey(7)), null);
});

test("a stored edit that already reached the server is not sent again", async () => {
  const server = new FakeServer();
  const storage = new MemoryStorage();
  const first = setup({ server, storage });
  server.loseResponses = 1;
  const id = first.state.create({ start: 1, end: 2 });
  await first.timers.advance(2000);
  const second = setup({ server, storage });
  assert.deepEqual(second.restored, { restored: 0, conflicts: 0 });
  await second.timers.advance(5000);
  assert.equal(server.writes, 1);
  assert.ok(second.state.get(id));
});

test("409: the server version is adopted, the local one kept; re-apply merges my fields", async () => {
  const server = new FakeServer();
  server.seed("s1", { start: 1, end: 2 });
  const a = setup({ server });
  const b = setup({ server });
  a.state.update("s1", { related: true });
  await a.timers.advance(2000);
  b.state.update("s1", { level: 5 });
  const seen = [];
  b.autosave.addEventListener("conflict", (e) => seen.push(e.detail.conflict));
  await b.timers.advance(2000);
  assert.equal(seen.length, 1);
  assert.equal(b.autosave.status.label, "Conflict");
  assert.equal(b.state.get("s1").related, true, "shows the server's version");
  assert.equal(b.autosave.conflicts.get("s1").local.level, 5, "keeps mine");
  assert.ok(b.storage.getItem(storageKey(7)).includes('"conflicts"'));
  b.autosave.reapply("s1");
  await b.timers.advance(2000);
  const row = server.rows.get("s1");
  assert.equal(row.related, true);
  assert.equal(row.level, 5);
  assert.equal(row.version, 3);
  assert.equal(b.autosave.status.label, "Saved");
});

test("409 on a segment deleted elsewhere: re-apply makes a new segment", async () => {
  const server = new FakeServer();
  server.seed("s1", { start: 1, end: 2 });
  const a = setup({ server });
  const b = setup({ server });
  a.state.remove("s1");
  await a.timers.advance(2000);
  b.state.update("s1", { level: 5 });
  await b.timers.advance(2000);
  assert.equal(b.state.get("s1"), null);
  const newId = b.autosave.reapply("s1");
  await b.timers.advance(2000);
  assert.notEqual(newId, "s1");
  assert.equal(server.rows.get(newId).level, 5);
});

test("422 keeps the edit as rejected until it changes", async () => {
  const server = new FakeServer();
  const api = server.api();
  const put = api.putSegment;
  let refuse = true;
  api.putSegment = async (...args) => {
    if (refuse) throw new ApiError({ status: 422, code: "validation", message: "overlaps", details: {} });
    return put(...args);
  };
  const state = new AnnotationState({ duration: 30 });
  const timers = new FakeTimers();
  const autosave = new Autosave({ state, api, assignmentId: 1, storage: new MemoryStorage(), timers });
  autosave.start([]);
  const id = state.create({ start: 1, end: 2 });
  await timers.advance(2000);
  assert.equal(autosave.status.state, "error");
  assert.ok(autosave.hasUnsent);
  refuse = false;
  state.update(id, { end: 3 });
  await timers.advance(2000);
  assert.equal(autosave.status.label, "Saved");
});

test("read_only / lease_lost stop the queue and keep the edits", async () => {
  const api = {
    putSegment: async () => {
      throw new ApiError({ status: 403, code: "read_only", message: "submitted" });
    },
  };
  const state = new AnnotationState({ duration: 30 });
  const timers = new FakeTimers();
  const storage = new MemoryStorage();
  const autosave = new Autosave({ state, api, assignmentId: 1, storage, timers });
  autosave.start([]);
  state.create({ start: 1, end: 2 });
  await timers.advance(2000);
  assert.equal(autosave.status.state, "error");
  assert.ok(storage.getItem(storageKey(1)));
});

test("503 busy: the status stays Saving…, the retry waits for Retry-After, saved once", async () => {
  const { state, autosave, server, storage, timers } = setup();
  server.busy = true;
  const id = state.create({ start: 1, end: 2 });
  await timers.advance(1000);
  assert.equal(server.attempts, 1);
  assert.equal(autosave.status.state, "saving");
  assert.equal(autosave.status.label, "Saving… server busy, 1 change waiting");
  assert.ok(storage.getItem(storageKey(7)).includes(id), "kept while the server is busy");
  await timers.advance(1500); // the 1 s backoff would have tried again by now
  assert.equal(server.attempts, 1);
  await timers.advance(500);
  assert.equal(server.attempts, 2);
  server.busy = false;
  await timers.advance(5000);
  assert.equal(autosave.status.label, "Saved");
  assert.equal(server.writes, 1);
  assert.equal(storage.getItem(storageKey(7)), null);
});

test("the API client reads a 503's envelope and Retry-After into the error", async () => {
  const fetchImpl = async () =>
    new Response(JSON.stringify({ error: { code: "busy", message: "busy", details: {} } }), {
      status: 503,
      headers: { "Retry-After": "2", "Content-Type": "application/json" },
    });
  const api = new Api({ fetchImpl });
  const error = await api.putSegment(1, "s1", {}).catch((e) => e);
  assert.ok(error instanceof ApiError);
  assert.equal(error.isBusy, true);
  assert.equal(error.retryable, true);
  assert.equal(error.retryAfterMs, 2000);
});
