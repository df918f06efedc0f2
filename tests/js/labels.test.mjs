// node --test: Labels reads everything from the API's labels block and keeps no copy of its own.
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { test } from "node:test";

import { Labels, UNSET_COLOUR } from "../../static/annotator/labels.js";

const vocabulary = JSON.parse(readFileSync(new URL("./vocabulary.json", import.meta.url), "utf8"));

test("levels come from the server's table: type × intensity ↔ level", () => {
  const labels = new Labels(vocabulary);
  assert.equal(labels.levelFor("iconic", "mid"), 6);
  assert.equal(labels.levelFor("metaphoric", "high"), 10);
  assert.equal(labels.levelFor("deictic", null), 2); // a graded type without intensity is low
  assert.equal(labels.levelFor("beat"), 1);
  assert.equal(labels.levelName(6), "iconic · mid");
  assert.equal(labels.levelName(0), "no gesture");
  assert.ok(labels.isGraded("iconic") && !labels.isGraded("beat"));
  assert.deepEqual(labels.intensities, ["low", "mid", "high"]);
  assert.equal(labels.neutral, 0);
  assert.equal(labels.emotionName(7), "disgust");
  assert.notEqual(labels.levelColour(10), labels.levelColour(8));
});

test("a server table that differs wins: no BEAT copy hides behind it", () => {
  const labels = new Labels({
    levels: [{ level: 0, label: "00_none", type: "none", intensity: null }],
    graded_types: [],
    intensities: [],
    flags: [],
    emotions: [{ id: 0, name: "calm" }],
  });
  assert.equal(labels.levelFor("iconic", "mid"), null);
  assert.equal(labels.levelName(6), "level 6");
  assert.equal(labels.emotionName(1), "class 1");
  assert.equal(new Labels().levelColour(3), UNSET_COLOUR);
});
