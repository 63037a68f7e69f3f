// The server's JSON API (python/phyllo/serve/_app.py): every failure comes back as
// {"error": "<one line>"}, thrown here as an ApiError carrying that line.

export class ApiError extends Error {
  constructor(message, status) {
    super(message);
    this.status = status;
  }
}

async function failure(response) {
  let message = `HTTP ${response.status}`;
  try {
    const body = await response.json();
    if (body && typeof body.error === "string") message = body.error;
  } catch {
    // not JSON: the status line is all there is
  }
  return new ApiError(message, response.status);
}

export async function getJson(path) {
  const r = await fetch(path, { headers: { accept: "application/json" } });
  if (!r.ok) throw await failure(r);
  return r.json();
}

// POST a JSON body; `as` is "json", "text" or "response" (the raw response, for
// streams), `signal` an AbortSignal.
export async function post(path, body, { as = "json", signal } = {}) {
  const r = await fetch(path, {
    method: "POST",
    headers: { "content-type": "application/json" },
    body: JSON.stringify(body),
    signal,
  });
  if (!r.ok) throw await failure(r);
  if (as === "response") return r;
  return as === "text" ? r.text() : r.json();
}

// The JSON objects of an NDJSON response, one callback each, until it ends.
export async function readLines(response, onLine) {
  const reader = response.body.getReader();
  const decoder = new TextDecoder();
  let buffered = "";
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    buffered += decoder.decode(value, { stream: true });
    let nl;
    while ((nl = buffered.indexOf("\n")) >= 0) {
      const line = buffered.slice(0, nl);
      buffered = buffered.slice(nl + 1);
      if (line.trim()) onLine(JSON.parse(line));
    }
  }
}

// Save `text` as a file through the browser's download.
export function download(text, filename, type) {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}
