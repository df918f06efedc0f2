// node --test: the key map is consistent — every key it lists reaches its action, none twice.
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { test } from "node:test";

import { buildKeymap, eventKeyName, indexKeymap, prettyKey, syntheticEvent } from "../../static/annotator/keys.js";
import { Labels } from "../../static/annotator/labels.js";

// The API's labels block (core_model/formats/labels.py::label_vocabulary; a Python test keeps it true).
const vocabulary = JSON.parse(readFileSync(new URL("./vocabulary.json", import.meta.url), "utf8"));
const labels = new Labels(vocabulary);

for (const kind of ["semantic", "emotion"]) {
  test(`${kind}: every listed key resolves to its own binding`, () => {
    const bindings = buildKeymap({ kind, labels });
    const byKey = indexKeymap(bindings); // throws on a key bound twice
    for (const b of bindings) {
      assert.ok(b.description && b.group && b.keys.length, `${b.action} is documented`);
      for (const key of b.keys) {
        const name = eventKeyName(syntheticEvent(key));
        assert.equal(name, key, `${key} round-trips`);
        assert.equal(byKey.get(name), b);
        assert.ok(prettyKey(key));
      }
    }
  });
}

test("the scheme the brief asks for is bound", () => {
  const names = new Set(buildKeymap({ kind: "semantic", labels }).flatMap((b) => b.keys));
  for (const k of ["Space", "ArrowLeft", "ArrowRight", "Shift+ArrowLeft", "a", "Shift+A", "Enter", ",", ".", "Tab", "e", "n", "p", "Alt+ArrowRight", "s", "Delete", "Backspace", "Ctrl+Z", "Ctrl+Shift+Z", "Ctrl+Y", "r", "b", "d", "i", "m", "1", "2", "3", "0", "+", "-", "?", "h", "[", "]"]) {
    assert.ok(names.has(k), k);
  }
  const emotion = new Set(buildKeymap({ kind: "emotion", labels }).flatMap((b) => b.keys));
  for (let d = 0; d < 8; d += 1) assert.ok(emotion.has(String(d)));
});

test("real key events: Shift, Ctrl/⌘, caps lock and AZERTY digits", () => {
  assert.equal(eventKeyName({ key: "A", shiftKey: true }), "Shift+A");
  assert.equal(eventKeyName({ key: "A", shiftKey: false }), "a"); // caps lock
  assert.equal(eventKeyName({ key: "z", metaKey: true }), "Ctrl+Z");
  assert.equal(eventKeyName({ key: "Z", ctrlKey: true, shiftKey: true }), "Ctrl+Shift+Z");
  assert.equal(eventKeyName({ key: "?", shiftKey: true }), "?");
  assert.equal(eventKeyName({ key: "&", code: "Digit1" }), "1");
  assert.equal(eventKeyName({ key: " " }), "Space");
  assert.equal(eventKeyName({ key: "Shift", shiftKey: true }), null);
});
