//! Reconnect delays: exponential with full jitter, capped.

export interface BackoffOptions {
  base_ms: number;
  max_ms: number;
  /** Random source in [0, 1); injectable for tests. */
  random?: () => number;
}

/** Delay before reconnect attempt `attempt` (0-based). */
export function backoffDelay(attempt: number, o: BackoffOptions): number {
  const ceiling = Math.min(o.max_ms, o.base_ms * 2 ** Math.min(attempt, 30));
  const r = (o.random ?? Math.random)();
  return Math.round(ceiling / 2 + (ceiling / 2) * r);
}
