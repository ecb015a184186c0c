//! The drive page's offer of a trainee's next program step
//! (`GET /api/programs/next`): what the step is, a button that creates its
//! session (`POST /api/sessions` with the program: the server takes course,
//! guidance and speed from the step), and when a retention test opens if
//! it is not open yet.

import { errorText } from '../../api/client';
import { nextSteps, startProgramStep } from '../../api/programs';
import { rememberGeometry } from '../../api/sessions';
import type { ProgramNext } from '../../api/types';
import { h, errorBox, setChildren } from '../../lib/dom';
import { nextStepText, opensAt } from '../../lib/programs';
import { go } from '../../router';

export interface NextStepPanel {
  el: HTMLElement;
  /** Shows the steps of `trainee` (an instructor's choice; the caller when undefined). */
  load: (trainee?: string) => Promise<void>;
}

function entry(p: ProgramNext, trainee: string | undefined, msg: HTMLElement): HTMLElement {
  const n = p.next;
  const opens = n ? opensAt(n) : null;
  const start = h('button', { type: 'button', class: 'primary program-start', 'data-program': p.program_id, disabled: !n || opens != null }, 'Start this run');
  start.addEventListener('click', async () => {
    start.disabled = true;
    msg.replaceChildren();
    try {
      const created = await startProgramStep(p.program_id, trainee);
      rememberGeometry(created.id, created.geometry);
      go(`/drive/${created.id}`);
    } catch (e) {
      msg.append(errorBox(`Could not start the step: ${errorText(e)}`));
      start.disabled = false;
    }
  });
  return h('div', { class: 'program-step', 'data-program': p.program_id, 'data-kind': n?.kind ?? 'complete' },
    h('p', { class: 'next-text' }, nextStepText(p.program_name, n)),
    opens ? h('p', { class: 'muted opens' }, `The retention test opens at ${opens.toLocaleString()}.`) : null,
    n ? h('p', null, start) : null,
  );
}

export function nextStepPanel(): NextStepPanel {
  const list = h('div');
  const msg = h('div');
  const title = h('h2', { style: 'margin-top:0' }, 'Your training program');
  const el = h('section', { class: 'card next-steps', hidden: true }, title, list, msg);
  let seq = 0;
  const load = async (trainee?: string) => {
    const mine = ++seq;
    try {
      const steps = await nextSteps(trainee);
      if (mine !== seq) return;
      const programs = steps.length === 1 ? 'program' : 'programs';
      title.textContent = trainee ? `Training ${programs} of ${trainee}` : `Your training ${programs}`;
      setChildren(list, steps.map((p) => entry(p, trainee, msg)));
      msg.replaceChildren();
      el.hidden = steps.length === 0;
    } catch (e) {
      if (mine !== seq) return;
      list.replaceChildren();
      setChildren(msg, errorBox(`Could not load the program steps: ${errorText(e)}`));
      el.hidden = false;
    }
  };
  return { el, load };
}
