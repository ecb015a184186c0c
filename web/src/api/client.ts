//! REST client: bearer token from the login page (localStorage), JSON in
//! and out, and every failure turned into an `ApiError` carrying the
//! server's stable code and its message in words.

const TOKEN_KEY = 'drivecoach.token';

export function getToken(): string | null {
  try {
    return localStorage.getItem(TOKEN_KEY);
  } catch {
    return null;
  }
}

export function setToken(token: string | null): void {
  if (token) localStorage.setItem(TOKEN_KEY, token);
  else localStorage.removeItem(TOKEN_KEY);
}

export class ApiError extends Error {
  constructor(
    /** Stable machine-readable code (`not_found`, `forbidden`, …, or `network` / `bad_response`). */
    readonly code: string,
    message: string,
    readonly status: number,
  ) {
    super(message);
    this.name = 'ApiError';
  }
}

/** Words for the user, from any thrown value. */
export function errorText(e: unknown): string {
  if (e instanceof ApiError) {
    const hint = HINTS[e.code];
    return hint ? `${e.message} (${hint})` : e.message;
  }
  if (e instanceof Error) return e.message;
  return String(e);
}

const HINTS: Record<string, string> = {
  unauthorized: 'enter a valid access token on the sign-in page',
  forbidden: 'your role may not do this',
  network: 'is the server running?',
};

function isErrorBody(v: unknown): v is { error: { code: string; message: string } } {
  if (typeof v !== 'object' || v === null || !('error' in v)) return false;
  const e = (v as { error: unknown }).error;
  return typeof e === 'object' && e !== null && typeof (e as { code?: unknown }).code === 'string';
}

export interface RequestOptions {
  method?: string;
  body?: unknown;
  signal?: AbortSignal;
}

export async function api<T>(path: string, opts: RequestOptions = {}): Promise<T> {
  const headers: Record<string, string> = { Accept: 'application/json' };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  let body: string | undefined;
  if (opts.body !== undefined) {
    headers['Content-Type'] = 'application/json';
    body = JSON.stringify(opts.body);
  }
  let res: Response;
  try {
    res = await fetch(path, { method: opts.method ?? 'GET', headers, body, signal: opts.signal ?? null });
  } catch (e) {
    if (e instanceof DOMException && e.name === 'AbortError') throw e;
    throw new ApiError('network', `Could not reach the server (${errorText(e)})`, 0);
  }
  const text = await res.text();
  let json: unknown = undefined;
  if (text) {
    try {
      json = JSON.parse(text);
    } catch {
      json = undefined;
    }
  }
  if (!res.ok) {
    if (isErrorBody(json)) throw new ApiError(json.error.code, json.error.message, res.status);
    throw new ApiError('http_' + res.status, `The server answered ${res.status} ${res.statusText}`.trim(), res.status);
  }
  if (text && json === undefined) throw new ApiError('bad_response', 'The server sent a response that is not JSON', res.status);
  return json as T;
}

/**
 * The ws(s):// URL of a session's WebSocket. With a token, a single-use
 * ticket is asked for first (`POST …/ws-ticket`), so the long-lived token
 * never sits in a URL; `query` is e.g. `role=viewer`.
 */
export async function sessionSocketUrl(id: string, query = ''): Promise<string> {
  const path = `/api/sessions/${encodeURIComponent(id)}`;
  const u = new URL(`${path}/ws`, location.href);
  u.protocol = u.protocol === 'https:' ? 'wss:' : 'ws:';
  u.search = query;
  if (getToken()) {
    const t = await api<{ ticket: string; expires_in_s: number }>(`${path}/ws-ticket`, { method: 'POST' });
    u.searchParams.set('ticket', t.ticket);
  }
  return u.toString();
}

/**
 * Saves a file the API serves (a recording) under `filename`. The request
 * carries the token in its header, so no token goes into a link.
 */
export async function download(path: string, filename: string): Promise<void> {
  const headers: Record<string, string> = {};
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  const res = await fetch(path, { headers });
  if (!res.ok) {
    const json: unknown = await res.json().catch(() => undefined);
    if (isErrorBody(json)) throw new ApiError(json.error.code, json.error.message, res.status);
    throw new ApiError('http_' + res.status, `The server answered ${res.status} ${res.statusText}`.trim(), res.status);
  }
  const url = URL.createObjectURL(await res.blob());
  const a = document.createElement('a');
  a.href = url;
  a.download = filename;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/**
 * A click handler for a recording link: without a token the link works as
 * it is; with one, the file is fetched with the header and saved.
 */
export function saveRecording(id: string): (ev: Event) => void {
  return (ev) => {
    if (!getToken()) return;
    ev.preventDefault();
    download(`/api/sessions/${encodeURIComponent(id)}/recording`, `${id}.mcap`).catch((e: unknown) => {
      alert(`Download failed: ${errorText(e)}`);
    });
  };
}
