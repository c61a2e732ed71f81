// Talking to /api/v1: JSON in and out, CSRF header on changes, and every
// failure turned into one readable message.

export const API = "/api/v1";
const CSRF_COOKIE = "dynolab_csrf";

export class ApiError extends Error {
  constructor(status, code, message, field = null) {
    super(message);
    this.status = status;
    this.code = code;
    this.field = field;
  }
}

function cookie(name) {
  const hit = document.cookie.split("; ").find((c) => c.startsWith(`${name}=`));
  return hit ? decodeURIComponent(hit.slice(name.length + 1)) : null;
}

/** A sentence for a student out of whatever the server or the network said. */
export function describe(error) {
  if (error instanceof ApiError) {
    // The field a 4xx blames; a 5xx (the server busy, or without a sandbox) blames nothing the user typed.
    const where = error.field && error.status < 500 ? ` (${error.field})` : "";
    if (error.status === 401) return "You are not logged in (or your login expired). Please log in again.";
    if (error.status === 403 && error.code === "csrf") return "The page's security token is stale: reload the page.";
    return `${error.message}${where}`;
  }
  if (error instanceof TypeError) return "The server cannot be reached. Is it running? Check your connection.";
  return String(error && error.message ? error.message : error);
}

async function parseError(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // not JSON: fall through to the status text
  }
  if (body && body.error) {
    const error = new ApiError(response.status, body.error.code, body.error.message, body.error.field ?? null);
    error.retryAfterS = Number(response.headers.get("Retry-After")) || null;
    error.detail = body.error;  // the envelope as sent: some errors carry more (a sheet's issues at their lines)
    return error;
  }
  if (body && body.detail) {
    const detail = Array.isArray(body.detail) ? body.detail.map((d) => d.msg).join("; ") : String(body.detail);
    return new ApiError(response.status, "error", detail);
  }
  return new ApiError(response.status, "http", `The server answered ${response.status} ${response.statusText}.`);
}

export async function request(method, path, body = undefined, extraHeaders = {}) {
  const headers = { Accept: "application/json", ...extraHeaders };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (!["GET", "HEAD"].includes(method)) {
    const token = cookie(CSRF_COOKIE);
    if (token) headers["X-CSRF-Token"] = token;
  }
  const response = await fetch(`${API}${path}`, {
    method,
    headers,
    credentials: "same-origin",
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (!response.ok) throw await parseError(response);
  if (response.status === 204) return null;
  const type = response.headers.get("Content-Type") || "";
  return type.includes("json") ? response.json() : response.text();
}

export const get = (path) => request("GET", path);
export const post = (path, body, headers = {}) => request("POST", path, body ?? {}, headers);
export const put = (path, body, headers = {}) => request("PUT", path, body, headers);
export const patch = (path, body) => request("PATCH", path, body);
export const del = (path) => request("DELETE", path);

const LOGIN_TRIES = 8;

/** Log in; a 503 (many logins at once) is retried after its Retry-After, as often as LOGIN_TRIES. */
export async function logIn(username, password, onWait = () => {}) {
  for (let attempt = 1; ; attempt += 1) {
    try {
      return await post("/auth/login", { username, password });
    } catch (error) {
      if (!(error instanceof ApiError) || error.status !== 503 || attempt >= LOGIN_TRIES) throw error;
      const waitS = Math.min(30, error.retryAfterS || 1) * (0.75 + 0.5 * Math.random()); // spread the retries
      onWait(waitS);
      await new Promise((resolve) => setTimeout(resolve, 1000 * waitS));
    }
  }
}

/** A WebSocket URL on this site. The session cookie authenticates the socket (the server checks its Origin):
 * never put a token in `path`'s query — the server refuses one, and URLs end up in logs. A script without
 * the cookie asks POST /api/v1/auth/ws-ticket for a one-use `?ticket=`. */
export function socketUrl(path) {
  if (/[?&][^=&]*(tok|%74|%54)/i.test(path)) throw new Error("socketUrl: no token in a WebSocket URL");
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${location.host}${API}${path}`;
}

/** Close codes 4000 + HTTP status (4401, 4403, 4404, …) carry the refusal's reason. */
export function describeClose(event) {
  if (event.code === 4401) return "The live stream needs you to log in again.";
  if (event.code === 4403) return "This session belongs to someone else.";
  if (event.code === 4404) return "This session no longer exists.";
  if (event.code >= 4000 && event.reason) return event.reason;
  return null;
}
