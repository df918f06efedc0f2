// Level, flag and emotion vocabularies: helpers that read the server's `labels` block
// (GET /api/assignments/{id} → labels) and fall back to BEAT's table when a field is missing.
// Pure module: no DOM, so node --test can import it.

export const TYPES = ["none", "beat", "deictic", "iconic", "metaphoric"];
export const GRADED_TYPES = ["deictic", "iconic", "metaphoric"];
export const INTENSITIES = ["low", "mid", "high"];

// BEAT's 11 levels (docs/design/formats.md#the-11-levels): 00_nogesture … 10_metaphoric_h.
export const BEAT_LEVELS = [
  { level: 0, label: "00_nogesture", type: "none", intensity: null },
  { level: 1, label: "01_beat_align", type: "beat", intensity: null },
  { level: 2, label: "02_deictic_l", type: "deictic", intensity: "low" },
  { level: 3, label: "03_deictic_m", type: "deictic", intensity: "mid" },
  { level: 4, label: "04_deictic_h", type: "deictic", intensity: "high" },
  { level: 5, label: "05_iconic_l", type: "iconic", intensity: "low" },
  { level: 6, label: "06_iconic_m", type: "iconic", intensity: "mid" },
  { level: 7, label: "07_iconic_h", type: "iconic", intensity: "high" },
  { level: 8, label: "08_metaphoric_l", type: "metaphoric", intensity: "low" },
  { level: 9, label: "09_metaphoric_m", type: "metaphoric", intensity: "mid" },
  { level: 10, label: "10_metaphoric_h", type: "metaphoric", intensity: "high" },
];

export const BEAT_EMOTIONS = [
  "neutral",
  "happiness",
  "anger",
  "sadness",
  "contempt",
  "surprise",
  "fear",
  "disgust",
].map((name, id) => ({ id, name }));

const LEVEL_COLOURS = {
  none: ["#98a2b3"],
  beat: ["#0e9384"],
  deictic: ["#84adff", "#2e6bf0", "#1d3f9e"],
  iconic: ["#fdb022", "#f79009", "#b54708"],
  metaphoric: ["#b692f6", "#7f56d9", "#53389e"],
};
const EMOTION_COLOURS = [
  "#98a2b3", // neutral
  "#fac515", // happiness
  "#f04438", // anger
  "#2e90fa", // sadness
  "#a15c07", // contempt
  "#fb6514", // surprise
  "#7a5af8", // fear
  "#16b364", // disgust
];
export const UNSET_COLOUR = "#d0d5dd";

export class Labels {
  constructor(labels = {}) {
    const levels = Array.isArray(labels.levels) && labels.levels.length ? labels.levels : BEAT_LEVELS;
    this.levels = levels.map((l) => ({
      level: l.level,
      label: l.label ?? String(l.level),
      type: l.type ?? BEAT_LEVELS[l.level]?.type ?? "none",
      intensity: l.intensity ?? null,
    }));
    this.byLevel = new Map(this.levels.map((l) => [l.level, l]));
    this.flags = Array.isArray(labels.flags) ? labels.flags : ["habit", "need_cut"];
    const emotions =
      Array.isArray(labels.emotions) && labels.emotions.length ? labels.emotions : BEAT_EMOTIONS;
    this.emotions = emotions.map((e) => ({ id: e.id, name: e.name }));
    this.emotionById = new Map(this.emotions.map((e) => [e.id, e]));
  }

  level(level) {
    return level == null ? null : (this.byLevel.get(level) ?? null);
  }

  /** The level for a gesture type and intensity ("low" | "mid" | "high" | null), or null. */
  levelFor(type, intensity) {
    const graded = GRADED_TYPES.includes(type);
    const found = this.levels.find(
      (l) => l.type === type && (graded ? l.intensity === (intensity ?? "low") : true),
    );
    return found ? found.level : null;
  }

  /** Short human name: "iconic · mid", "beat", "no gesture". */
  levelName(level) {
    const l = this.level(level);
    if (!l) return level == null ? "no level" : `level ${level}`;
    if (l.type === "none") return "no gesture";
    return l.intensity ? `${l.type} · ${l.intensity}` : l.type;
  }

  levelColour(level) {
    const l = this.level(level);
    if (!l) return UNSET_COLOUR;
    const shades = LEVEL_COLOURS[l.type] ?? LEVEL_COLOURS.none;
    const i = l.intensity ? Math.max(0, INTENSITIES.indexOf(l.intensity)) : 0;
    return shades[Math.min(i, shades.length - 1)];
  }

  emotionName(id) {
    return id == null ? "no class" : (this.emotionById.get(id)?.name ?? `class ${id}`);
  }

  emotionColour(id) {
    return id == null ? UNSET_COLOUR : (EMOTION_COLOURS[id] ?? UNSET_COLOUR);
  }
}
