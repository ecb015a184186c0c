//! A session's WebSocket: reconnects with exponential backoff, reports its
//! state for the connection badge, and hands each server frame (`ServerMsg`)
//! to the page's handler for its `type`: every page must handle every kind
//! (`state`, `status`, `meta`, `summary`, `error`), so a new kind in the
//! schema is a type error until it does. A frame that is not JSON reaches
//! the `error` handler like a server `error` frame, so the page can show it
//! in words.

import { backoffDelay } from '../lib/backoff';
import type { ServerMsg } from './types';

export type ConnState =
  | { kind: 'connecting'; attempt: number }
  | { kind: 'open' }
  | { kind: 'waiting'; attempt: number; retry_in_ms: number; reason: string }
  | { kind: 'closed'; reason: string };

/** One handler per kind of server frame. */
export type ServerMsgHandlers = { [K in ServerMsg['type']]: (msg: Extract<ServerMsg, { type: K }>) => void };

/** Calls the handler for a parsed frame's `type`; frames of a kind this build does not know are ignored. */
export function dispatchServerMsg(raw: unknown, on: ServerMsgHandlers): void {
  if (typeof raw !== 'object' || raw === null) return;
  const type = (raw as { type?: unknown }).type;
  if (typeof type !== 'string' || !Object.hasOwn(on, type)) return;
  (on[type as ServerMsg['type']] as (msg: ServerMsg) => void)(raw as ServerMsg);
}

export interface SocketOptions {
  /** Handlers of the server's frames, by `type`. */
  messages: ServerMsgHandlers;
  onState: (s: ConnState) => void;
  /** Called after every (re)connect, e.g. to resend the current state. */
  onOpen?: () => void;
  base_ms?: number;
  max_ms?: number;
}

/**
 * Close codes after which reconnecting cannot help (policy, auth). A normal
 * close (1000) is retried too: the server also closes normally when it shuts
 * down, and the page learns from the REST API whether the session still
 * exists (see `sessionGone`).
 */
const FINAL_CLOSE_CODES = new Set([1002, 1003, 1007, 1008, 1009, 4000, 4001, 4003, 4004, 4404, 4409, 4410]);

export class ReconnectingSocket {
  private ws: WebSocket | null = null;
  private attempt = 0;
  private timer: ReturnType<typeof setTimeout> | null = null;
  private stopped = false;

  constructor(
    private readonly url: () => string | Promise<string>,
    private readonly o: SocketOptions,
  ) {
    this.connect();
  }

  get isOpen(): boolean {
    return this.ws?.readyState === WebSocket.OPEN;
  }

  send(msg: unknown): boolean {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return false;
    this.ws.send(JSON.stringify(msg));
    return true;
  }

  /** Closes for good (no reconnect). */
  close(reason = 'closed'): void {
    this.stopped = true;
    if (this.timer) clearTimeout(this.timer);
    this.timer = null;
    if (this.ws && this.ws.readyState <= WebSocket.OPEN) this.ws.close(1000, reason);
    this.ws = null;
    this.o.onState({ kind: 'closed', reason });
  }

  private connect(): void {
    if (this.stopped) return;
    this.o.onState({ kind: 'connecting', attempt: this.attempt });
    Promise.resolve()
      .then(() => this.url())
      .then(
        (url) => this.open(url),
        (e: unknown) => {
          // No address (the ticket request failed): 4xx ends it, the rest is retried.
          const status = (e as { status?: number }).status ?? 0;
          const reason = e instanceof Error ? e.message : String(e);
          if (status >= 400 && status < 500 && status !== 429) {
            this.stopped = true;
            this.o.onState({ kind: 'closed', reason });
          } else {
            this.retry(reason);
          }
        },
      );
  }

  private retry(reason: string): void {
    if (this.stopped) return;
    const retry_in_ms = backoffDelay(this.attempt, { base_ms: this.o.base_ms ?? 250, max_ms: this.o.max_ms ?? 8000 });
    this.attempt++;
    this.o.onState({ kind: 'waiting', attempt: this.attempt, retry_in_ms, reason });
    this.timer = setTimeout(() => this.connect(), retry_in_ms);
  }

  private open(url: string): void {
    if (this.stopped) return;
    let ws: WebSocket;
    try {
      ws = new WebSocket(url);
    } catch (e) {
      this.o.onState({ kind: 'closed', reason: `bad WebSocket address: ${String(e)}` });
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      this.o.onState({ kind: 'open' });
      this.o.onOpen?.();
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data !== 'string') return;
      let msg: unknown;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        this.o.messages.error({ type: 'error', code: 'bad_frame', message: 'The server sent a frame that is not JSON' });
        return;
      }
      dispatchServerMsg(msg, this.o.messages);
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws || this.stopped) return;
      this.ws = null;
      const reason = ev.reason || describeClose(ev.code);
      if (FINAL_CLOSE_CODES.has(ev.code)) {
        this.stopped = true;
        this.o.onState({ kind: 'closed', reason });
        return;
      }
      this.retry(reason);
    };
  }
}

function describeClose(code: number): string {
  switch (code) {
    case 1000:
      return 'closed by the server';
    case 1001:
      return 'the server is going away';
    case 1006:
      return 'connection lost';
    case 1008:
      return 'refused by the server (policy)';
    case 1009:
      return 'message too big';
    case 1011:
      return 'server error';
    default:
      return `closed (code ${code})`;
  }
}

export function connLabel(s: ConnState): string {
  switch (s.kind) {
    case 'connecting':
      return s.attempt === 0 ? 'connecting…' : `reconnecting (attempt ${s.attempt + 1})…`;
    case 'open':
      return 'connected';
    case 'waiting':
      return `${s.reason}; retrying in ${(s.retry_in_ms / 1000).toFixed(1)} s`;
    case 'closed':
      return `disconnected: ${s.reason}`;
  }
}
