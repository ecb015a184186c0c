//! The sessions list: filters (trainee, mode, course, guidance, verdict,
//! assisted, date, live only; a program from the address), all applied by
//! the API; live sessions marked and linked to the live view; the server's
//! verdict, assistance and score per run; reviews, MCAP downloads, deletion
//! for instructors. Refreshes every few seconds.

import { api, errorText, saveRecording } from '../api/client';
import { listCourses } from '../api/courses';
import { listSessions, type SessionFilter } from '../api/sessions';
import type { SessionInfo } from '../api/types';
import { currentUser, isInstructor } from '../app';
import { h, setChildren, errorBox, formatDateTime } from '../lib/dom';
import { fmt, formatLapTime } from '../lib/units';
import { MISSING, assistanceBrief, isAssisted, rmsErrorDeg, scoreText, verdictWord } from '../lib/verdict';
import type { Cleanup } from '../router';

const REFRESH_MS = 3000;

/** A date input (local day) as RFC 3339, the start or the end of that day. */
export function dayBound(day: string, end: boolean): string | undefined {
  if (!day) return undefined;
  const d = new Date(`${day}T${end ? '23:59:59.999' : '00:00:00'}`);
  return Number.isNaN(d.getTime()) ? undefined : d.toISOString();
}

/** Column headings; the numeric ones are right-aligned. */
const COLUMNS: Array<[string, boolean]> = [
  ['started', false], ['trainee', false], ['mode', false], ['course', false], ['guidance', false], ['state', false],
  ['time', true], ['cones', true], ['RMS err °', true], ['verdict', false], ['assisted', false], ['score', true], ['', false],
];

export function sessionRow(s: SessionInfo, onDelete: (s: SessionInfo) => void): HTMLTableRowElement {
  const sum = s.summary ?? null;
  const verdict = verdictWord(sum);
  const assisted = sum?.assistance ? (isAssisted(sum) ? 'yes' : 'no') : null;
  return h('tr', { 'data-session': s.id, 'data-verdict': verdict ?? 'none', 'data-assisted': assisted ?? 'none', class: s.live ? 'live' : null },
    h('td', null, formatDateTime(s.created_at)),
    h('td', null, h('a', { href: `#/progress/${encodeURIComponent(s.trainee)}` }, s.trainee)),
    h('td', null, s.mode),
    h('td', { class: 'course' }, s.course),
    h('td', { class: 'guidance' }, s.guidance),
    h('td', null, s.live ? h('span', { class: 'badge live' }, `live · ${s.state}`) : h('span', { class: 'badge' }, s.state)),
    h('td', { class: 'num' }, sum ? formatLapTime(sum.duration_s) : '–'),
    h('td', { class: 'num' }, sum ? String(sum.cones_hit) : '–'),
    h('td', { class: 'num' }, sum ? fmt(rmsErrorDeg(sum), 1) : '–'),
    h('td', { class: 'verdict-cell' }, verdict ? h('span', { class: `verdict small ${verdict}` }, verdict) : MISSING),
    h('td', { class: 'assisted-cell' }, assisted === 'yes' ? h('span', { class: 'badge assisted' }, 'assisted') : assisted ?? MISSING,
      sum?.assistance ? h('div', { class: 'muted small assistance' }, assistanceBrief(sum.assistance)) : null),
    h('td', { class: 'num score-cell' }, sum ? scoreText(sum) : '–'),
    h('td', null,
      s.live && s.owner === currentUser()?.name ? [h('a', { href: `#/drive/${s.id}`, class: 'drive-link' }, 'drive'), ' '] : null,
      s.live
        ? h('a', { href: `#/live/${s.id}`, class: 'watch' }, 'watch live')
        : h('a', { href: `#/sessions/${s.id}`, class: 'review' }, 'review'),
      ' ',
      !s.live ? h('a', { href: `/api/sessions/${s.id}/recording`, download: `${s.id}.mcap`, class: 'muted', onclick: saveRecording(s.id) }, 'MCAP') : null,
      ' ',
      isInstructor() && !s.live ? h('button', { type: 'button', class: 'link', onclick: () => onDelete(s) }, 'delete') : null,
    ),
  );
}

export async function sessionsPage(root: HTMLElement, _p: Record<string, string>, query: URLSearchParams): Promise<Cleanup> {
  const me = currentUser();
  const trainee = h('input', { name: 'trainee', placeholder: 'any', value: query.get('trainee') ?? (isInstructor() ? '' : me?.name ?? ''), readOnly: !isInstructor() });
  const mode = h('select', { name: 'mode' }, ...['', 'trainee', 'autopilot', 'demo'].map((m) => h('option', { value: m }, m || 'any')));
  mode.value = query.get('mode') ?? '';
  const choice = (name: string, options: Array<[string, string]>) => {
    const el = h('select', { name }, ...options.map(([v, label]) => h('option', { value: v }, label)));
    el.value = query.get(name) ?? '';
    return el;
  };
  const course = choice('course', [['', 'any']]);
  const guidance = choice('guidance', [['', 'any'], ['off', 'off'], ['fixed', 'fixed'], ['fading', 'fading']]);
  const verdict = choice('passed', [['', 'any'], ['true', 'pass'], ['false', 'fail']]);
  const assisted = choice('assisted', [['', 'any'], ['true', 'assisted'], ['false', 'not assisted']]);
  const program = query.get('program') ?? '';
  const since = h('input', { type: 'date', name: 'since' });
  const until = h('input', { type: 'date', name: 'until' });
  const liveOnly = h('input', { type: 'checkbox', name: 'live' });
  const msg = h('div');
  const coursesMsg = h('div');
  const body = h('tbody');
  const count = h('span', { class: 'muted' });
  root.append(
    h('h1', null, isInstructor() ? 'Sessions' : 'My sessions'),
    h('form', { class: 'row card', onsubmit: (e: Event) => { e.preventDefault(); void refresh(); } },
      h('label', null, 'Trainee', trainee),
      h('label', null, 'Mode', mode),
      h('label', null, 'Course', course),
      h('label', null, 'Guidance', guidance),
      h('label', null, 'Verdict', verdict),
      h('label', null, 'Assisted', assisted),
      h('label', null, 'From', since),
      h('label', null, 'To', until),
      h('label', { style: 'flex-direction:row;align-items:center;gap:.4rem' }, liveOnly, 'live only'),
      h('button', { type: 'submit' }, 'Filter'),
      count,
    ),
    ...(program ? [h('p', { class: 'muted' }, `Runs of program ${program} only. `, h('a', { href: `#/programs/${encodeURIComponent(program)}` }, 'Its dashboard'), ' · ', h('a', { href: '#/sessions' }, 'all sessions'))] : []),
    coursesMsg,
    msg,
    h('table', { class: 'sessions' },
      h('thead', null, h('tr', null, ...COLUMNS.map(([t, num]) => h('th', { class: num ? 'num' : null }, t)))),
      body,
    ),
  );
  for (const el of [mode, course, guidance, verdict, assisted, since, until, liveOnly]) el.addEventListener('change', () => void refresh());
  const bool = (v: string) => (v === '' ? undefined : v === 'true');

  let ctl: AbortController | null = null;
  const refresh = async () => {
    ctl?.abort();
    ctl = new AbortController();
    const f: SessionFilter = {
      trainee: trainee.value.trim() || undefined, mode: mode.value || undefined, since: dayBound(since.value, false), until: dayBound(until.value, true), live: liveOnly.checked,
      course: course.value || undefined, guidance: guidance.value || undefined, passed: bool(verdict.value), assisted: bool(assisted.value), program: program || undefined,
    };
    try {
      const list = await listSessions(f, ctl.signal);
      list.sort((a, b) => (a.live === b.live ? b.created_at.localeCompare(a.created_at) : a.live ? -1 : 1));
      setChildren(body, list.map((s) => sessionRow(s, onDelete)));
      if (list.length === 0) body.append(h('tr', null, h('td', { colspan: COLUMNS.length, class: 'muted' }, 'No sessions match.')));
      count.textContent = `${list.length} session${list.length === 1 ? '' : 's'} · ${list.filter((s) => s.live).length} live`;
      msg.replaceChildren();
    } catch (e) {
      if (e instanceof DOMException && e.name === 'AbortError') return;
      setChildren(msg, errorBox(`Could not load the sessions: ${errorText(e)}`));
    }
  };
  const onDelete = async (s: SessionInfo) => {
    if (!confirm(`Delete the session of ${s.trainee} from ${formatDateTime(s.created_at)} and its recording?`)) return;
    try {
      await api(`/api/sessions/${s.id}`, { method: 'DELETE' });
      await refresh();
    } catch (e) {
      setChildren(msg, errorBox(`Could not delete: ${errorText(e)}`));
    }
  };
  try {
    const wanted = query.get('course') ?? '';
    for (const c of await listCourses()) course.append(h('option', { value: c.name }, c.name));
    course.value = wanted;
  } catch (e) {
    setChildren(coursesMsg, errorBox(`Could not load the courses for the filter: ${errorText(e)}`));
  }
  await refresh();
  const timer = setInterval(() => void refresh(), REFRESH_MS);
  return () => {
    clearInterval(timer);
    ctl?.abort();
  };
}
