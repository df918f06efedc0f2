// @ts-check
// Fetch wrapper for the annotation API (annotator/api.py; its OpenAPI schema is served at
// /api/openapi.json): session cookies, the CSRF header on unsafe methods, and ONE error type
// built from the server's error envelope {"error": {"code", "message", "details"}}.
// Network failures become ApiError with status 0.

export class ApiError extends Error {
  /**
   * @param {{ status?: number, code?: string, message?: string, details?: any, retryAfterMs?: number | null }} [fields]
   */
  constructor({ status = 0, code = "network", message = "", details = {}, retryAfterMs = null } = {}) {
    super(message || code);
    this.name = "ApiError";
    this.status = status;
    this.code = code;
    this.details = details ?? {};
    this.retryAfterMs = retryAfterMs; // from a Retry-After header in seconds (503 busy)
  }

  /** The server is there but asked us to come back later (a locked database: 503 "busy"). */
  get isBusy() {
    return this.status === 503 && this.code === "busy";
  }

  get isNetwork() {
    return this.status === 0;
  }

  /** Worth sending again later: the network, the server's own failures, an expired login. */
  get retryable() {
    return (
      this.status === 0 ||
      this.status >= 500 ||
      this.status === 408 ||
      this.status === 429 ||
      this.code === "not_authenticated" ||
      this.status === 401
    );
  }
}

/** @param {string} name */
function cookie(name) {
  if (typeof document === "undefined") return null;
  for (const part of document.cookie.split(";")) {
    const [key, ...rest] = part.trim().split("=");
    if (key === name) return decodeURIComponent(rest.join("="));
  }
  return null;
}

export class Api {
  /**
   * @param {{ base?: string, csrfToken?: string, fetchImpl?: typeof fetch | null }} [options]
   */
  constructor({ base = "/api/", csrfToken = "", fetchImpl = null } = {}) {
    this.base = base.endsWith("/") ? base : `${base}/`;
    this.csrfToken = csrfToken;
    this.fetch = fetchImpl ?? ((input, init) => globalThis.fetch(input, init));
  }

  /**
   * @param {string} method
   * @param {string} path
   * @param {{ body?: any, query?: Record<string, any> }} [options]
   */
  async request(method, path, { body, query } = {}) {
    let url = this.base + path.replace(/^\//, "");
    if (query) {
      const params = new URLSearchParams();
      for (const [k, v] of Object.entries(query)) if (v != null) params.set(k, String(v));
      url += `?${params}`;
    }
    /** @type {Record<string, string>} */
    const headers = { Accept: "application/json" };
    if (body !== undefined) headers["Content-Type"] = "application/json";
    if (!["GET", "HEAD", "OPTIONS"].includes(method)) {
      headers["X-CSRFToken"] = cookie("csrftoken") || this.csrfToken;
    }
    let response;
    try {
      response = await this.fetch(url, {
        method,
        headers,
        credentials: "same-origin",
        cache: "no-store",
        body: body === undefined ? undefined : JSON.stringify(body),
      });
    } catch (error) {
      throw new ApiError({ status: 0, code: "network", message: `Network error: ${error.message}` });
    }
    let data = null;
    const text = await response.text().catch(() => "");
    if (text) {
      try {
        data = JSON.parse(text);
      } catch {
        data = null;
      }
    }
    if (!response.ok) {
      const envelope = data && typeof data === "object" ? data.error : null;
      const retryAfter = Number.parseInt(response.headers?.get?.("Retry-After") ?? "", 10);
      throw new ApiError({
        retryAfterMs: Number.isFinite(retryAfter) ? retryAfter * 1000 : null,
        status: response.status,
        code: envelope?.code ?? (response.status >= 500 ? "server_error" : `http_${response.status}`),
        message: envelope?.message ?? `${response.status} ${response.statusText || "error"}`,
        details: envelope?.details ?? {},
      });
    }
    return data;
  }

  /** @param {number} id */
  getAssignment(id) {
    return this.request("GET", `assignments/${id}`);
  }

  /**
   * @param {number} assignmentId
   * @param {string} segmentId
   * @param {object} body
   */
  putSegment(assignmentId, segmentId, body) {
    return this.request("PUT", `assignments/${assignmentId}/segments/${segmentId}`, { body });
  }

  /**
   * @param {number} assignmentId
   * @param {string} segmentId
   * @param {number} baseVersion
   */
  deleteSegment(assignmentId, segmentId, baseVersion) {
    return this.request("DELETE", `assignments/${assignmentId}/segments/${segmentId}`, {
      query: { base_version: baseVersion },
    });
  }

  /** @param {number} assignmentId */
  submit(assignmentId) {
    return this.request("POST", `assignments/${assignmentId}/submit`, { body: {} });
  }

  /**
   * @param {number} assignmentId
   * @param {number} activeSeconds
   */
  heartbeat(assignmentId, activeSeconds) {
    return this.request("POST", `assignments/${assignmentId}/heartbeat`, {
      body: { active_seconds: activeSeconds },
    });
  }
}
