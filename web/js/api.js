// The JSON API of `cofs serve` (src/serve/api.h) as async functions. Errors come back as
// exceptions whose message is the server's {"error": ...} text.

async function call(method, path, body) {
  const opts = { method, headers: {} };
  if (body !== undefined) {
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  const r = await fetch(path, opts);
  const type = r.headers.get("Content-Type") || "";
  if (!r.ok) {
    let msg = `${r.status}`;
    try { msg = (await r.json()).error || msg; } catch (_) { /* not JSON */ }
    throw new Error(msg);
  }
  return type.startsWith("application/json") ? r.json() : r.blob();
}

export const health = () => call("GET", "/health");
export const rooms = () => call("GET", "/api/rooms");
export const floors = (roomType, n = 8, seed = 1) =>
  call("GET", `/api/floors?room_type=${encodeURIComponent(roomType)}&n=${n}&seed=${seed}`);
export const generate = (req) => call("POST", "/api/generate", req);
export const complete = (req) => call("POST", "/api/complete", req);
export const query = (req) => call("POST", "/api/query", req);
export const outliers = (req) => call("POST", "/api/outliers", req);
export const score = (req) => call("POST", "/api/score", req);
export const render = (req) => call("POST", "/api/render", req);
export const exportScene = (req) => call("POST", "/api/export", req);
