// @ts-check
// The audio element that is the tool's clock.
//
// Chromium can only seek a media element freely when the server answers byte-range requests
// (206). The take-file view may not, so the first request asks for a range: a 206 means the
// element can stream the URL itself; a plain 200 means we read that same response as a Blob
// and play it from an object URL, which always seeks (a 10-minute 16 kHz WAV is ~19 MB).

/**
 * @param {string} url
 * @param {{ signal?: AbortSignal }} [options]
 */
export async function mediaSource(url, { signal } = {}) {
  const response = await fetch(url, {
    credentials: "same-origin",
    headers: { Range: "bytes=0-1" },
    signal,
  });
  if (response.status === 206) {
    response.body?.cancel().catch(() => {});
    return { src: url, streamed: true };
  }
  if (!response.ok) throw new Error(`audio: HTTP ${response.status}`);
  const blob = await response.blob();
  return { src: URL.createObjectURL(blob), streamed: false, blob };
}

/**
 * Return the audio element that is the clock, appended to the container when one is given.
 * @param {{ src: string, container?: HTMLElement | null }} options
 */
export function createClock({ src, container = null }) {
  const audio = document.createElement("audio");
  audio.preload = "auto";
  audio.className = "tool-audio";
  audio.src = src;
  audio.preservesPitch = true;
  if (container) container.append(audio);
  return audio;
}

/**
 * Resolve once the element knows its duration and can seek (or reject on a media error).
 * @template {HTMLMediaElement} M
 * @param {M} media
 * @returns {Promise<M>}
 */
export function whenReady(media) {
  if (media.readyState >= 1) return Promise.resolve(media);
  return new Promise((resolve, reject) => {
    const ok = () => {
      media.removeEventListener("error", bad);
      resolve(media);
    };
    const bad = () => {
      media.removeEventListener("loadedmetadata", ok);
      reject(new Error(`audio: ${media.error?.message || "cannot be played"}`));
    };
    media.addEventListener("loadedmetadata", ok, { once: true });
    media.addEventListener("error", bad, { once: true });
  });
}
