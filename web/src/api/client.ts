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

/** Adds the token to a URL for links and WebSockets (which cannot carry headers). */
export function withToken(url: string): string {
  const token = getToken();
  if (!token) return url;
  const u = new URL(url, location.href);
  u.searchParams.set('token', token);
  return u.pathname.startsWith('/') && url.startsWith('/') ? u.pathname + u.search : u.toString();
}

/** Absolute ws(s):// URL for a server path. */
export function wsUrl(path: string): string {
  const u = new URL(path, location.href);
  u.protocol = u.protocol === 'https:' ? 'wss:' : 'ws:';
  const token = getToken();
  if (token) u.searchParams.set('token', token);
  return u.toString();
}
