// @ts-check
// Level, flag and emotion vocabularies: helpers around the server's `labels` block
// (GET /api/assignments/{id} → labels, core_model/formats/labels.py::label_vocabulary), the one
// definition of BEAT's labels; this module only adds colours and names for display.
// Pure module: no DOM, so node --test can import it.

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

/**
 * The API's labels block (core_model/formats/labels.py::label_vocabulary).
 * @typedef {{ level: number, label?: string, type?: string, intensity?: string | null }} LevelIn
 * @typedef {{
 *   levels?: LevelIn[], types?: string[], graded_types?: string[], intensities?: string[],
 *   flags?: string[], emotions?: { id: number, name: string }[],
 * }} Vocabulary
 * @typedef {{ level: number, label: string, type: string, intensity: string | null }} Level
 */

/** @type {Record<string, string[]>} */
const SHADES = LEVEL_COLOURS;

export class Labels {
  /** @param {Vocabulary} [labels] */
  constructor(labels = {}) {
    /** @type {Level[]} */
    this.levels = (labels.levels ?? []).map((l) => ({
      level: l.level,
      label: l.label ?? String(l.level),
      type: l.type ?? "none",
      intensity: l.intensity ?? null,
    }));
    this.byLevel = new Map(this.levels.map((l) => [l.level, l]));
    this.types = labels.types ?? [];
    this.gradedTypes = labels.graded_types ?? [];
    this.intensities = labels.intensities ?? [];
    this.flags = labels.flags ?? [];
    this.emotions = (labels.emotions ?? []).map((e) => ({ id: e.id, name: e.name }));
    this.emotionById = new Map(this.emotions.map((e) => [e.id, e]));
    this.neutral = this.emotions.find((e) => e.name === "neutral")?.id ?? this.emotions[0]?.id ?? null;
  }

  /** @param {string | null | undefined} type */
  isGraded(type) {
    return type != null && this.gradedTypes.includes(type);
  }

  /**
   * @param {number | null | undefined} level
   * @returns {Level | null}
   */
  level(level) {
    return level == null ? null : (this.byLevel.get(level) ?? null);
  }

  /**
   * The level for a gesture type and intensity ("low" | "mid" | "high" | null), or null.
   * @param {string} type
   * @param {string | null} [intensity]
   * @returns {number | null}
   */
  levelFor(type, intensity) {
    const graded = this.isGraded(type);
    const found = this.levels.find((l) => l.type === type && (graded ? l.intensity === (intensity ?? "low") : true));
    return found ? found.level : null;
  }

  /**
   * Short human name: "iconic · mid", "beat", "no gesture".
   * @param {number | null | undefined} level
   */
  levelName(level) {
    const l = this.level(level);
    if (!l) return level == null ? "no level" : `level ${level}`;
    if (l.type === "none") return "no gesture";
    return l.intensity ? `${l.type} · ${l.intensity}` : l.type;
  }

  /** @param {number | null | undefined} level */
  levelColour(level) {
    const l = this.level(level);
    if (!l) return UNSET_COLOUR;
    const shades = SHADES[l.type] ?? SHADES.none;
    const i = l.intensity ? Math.max(0, this.intensities.indexOf(l.intensity)) : 0;
    return shades[Math.min(i, shades.length - 1)];
  }

  /** @param {number | null | undefined} id */
  emotionName(id) {
    return id == null ? "no class" : (this.emotionById.get(id)?.name ?? `class ${id}`);
  }

  /** @param {number | null | undefined} id */
  emotionColour(id) {
    return id == null ? UNSET_COLOUR : (EMOTION_COLOURS[id] ?? UNSET_COLOUR);
  }
}
