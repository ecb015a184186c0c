//! The session form: trainee, course, guidance, speed control, and above
//! it the trainee's next program step if they are enrolled in a program.
//! Creating the session (`POST /api/sessions`) leads to the drive view,
//! which draws the geometry that came with the create response.

import { api, errorText } from '../../api/client';
import { listCourses } from '../../api/courses';
import { rememberGeometry } from '../../api/sessions';
import type { CourseName, CreateSessionBody, CreateSessionResponse, ExpertChoice, WheelSource } from '../../api/types';
import { currentUser, isInstructor } from '../../app';
import { h, errorBox } from '../../lib/dom';
import { go } from '../../router';
import { gamepadPanel } from './calibrate';
import { nextStepPanel } from './next';
import { EXPERTS } from '../runs';
import { wheelChoice } from '../../wheel/panel';

export interface SessionChoices {
  trainee: string;
  course: CourseName;
  guidance: 'fading' | 'fixed' | 'half' | 'off';
  speed: 'pedals' | 'constant' | 'random';
  kmh: number;
  seed: number;
  expert: ExpertChoice;
  /** A force-feedback wheel (WebHID) instead of the simulated one. */
  wheel?: WheelSource;
  /** That wheel's peak torque, N·m: guidance's τ_max is kept within it. */
  wheelPeakNm?: number | null;
}

/** The server's default guidance torque limit τ_max, N·m. */
export const TORQUE_MAX_DEFAULT_NM = 3;

/** The `POST /api/sessions` body for the form's choices. */
export function createBody(c: SessionChoices): CreateSessionBody {
  const chosen: NonNullable<CreateSessionBody['guidance']> =
    c.guidance === 'half' ? { mode: 'fixed', authority: 0.5 } : c.guidance === 'fixed' ? { mode: 'fixed', authority: 1 } : { mode: c.guidance };
  // A physical wheel's motor gives at most its peak: the server's τ_max (3 N·m by default) is kept within it.
  const peak = c.wheel === 'physical' && c.wheelPeakNm != null && c.wheelPeakNm > 0 ? Math.min(TORQUE_MAX_DEFAULT_NM, c.wheelPeakNm) : null;
  const guidance: CreateSessionBody['guidance'] = peak == null ? chosen : { ...chosen, torque_max_nm: peak };
  const speed: CreateSessionBody['speed'] =
    c.speed === 'pedals'
      ? { kind: 'pedals', initial_speed_mps: 0 }
      : c.speed === 'constant'
        ? { kind: 'constant', kmh: c.kmh }
        : { kind: 'random', seed: c.seed };
  return { mode: 'trainee', trainee: c.trainee, course: c.course, guidance, speed, seed: c.seed, expert: c.expert, ...(c.wheel === 'physical' ? { wheel: 'physical' as const } : {}) };
}

export async function setupView(root: HTMLElement): Promise<() => void> {
  const me = currentUser();
  const msg = h('div');
  const courseSel = h('select', { name: 'course' });
  const trainee = h('input', { name: 'trainee', value: me?.name ?? '', required: true, readOnly: !isInstructor(), title: isInstructor() ? 'who drives' : 'you drive your own sessions' });
  const guidance = h('select', { name: 'guidance' },
    h('option', { value: 'fading' }, 'Fading (help fades as you improve)'),
    h('option', { value: 'fixed' }, 'Full guidance (authority 1)'),
    h('option', { value: 'half' }, 'Half guidance (authority 0.5)'),
    h('option', { value: 'off' }, 'No guidance'),
  );
  const speed = h('select', { name: 'speed' },
    h('option', { value: 'pedals' }, 'Pedals: throttle and brake (W/S, triggers)'),
    h('option', { value: 'constant' }, 'Cruise at a set speed'),
    h('option', { value: 'random' }, 'Cruise on a speed profile (15–60 km/h)'),
  );
  const kmh = h('input', { name: 'kmh', type: 'number', min: 5, max: 80, step: 5, value: 40 });
  const seed = h('input', { name: 'seed', type: 'number', min: 0, step: 1, value: 1 });
  const expert = h('select', { name: 'expert' }, ...EXPERTS.map(([v, label]) => h('option', { value: v }, label)));
  const kmhLabel = h('label', null, 'Cruise speed, km/h', kmh);
  const wheel = wheelChoice();
  const syncSpeed = () => (kmhLabel.hidden = speed.value !== 'constant');
  speed.addEventListener('change', syncSpeed);
  syncSpeed();

  const submit = h('button', { type: 'submit', class: 'primary' }, 'Create session and drive');
  const form = h('form', {
      class: 'card',
      onsubmit: async (ev: Event) => {
        ev.preventDefault();
        msg.replaceChildren();
        const noWheel = wheel.problem();
        if (noWheel) return void msg.append(errorBox(noWheel));
        submit.disabled = true;
        try {
          const body = createBody({
            trainee: trainee.value.trim(),
            course: courseSel.value as CourseName,
            guidance: guidance.value as SessionChoices['guidance'],
            speed: speed.value as SessionChoices['speed'],
            kmh: Number(kmh.value),
            seed: Number(seed.value),
            expert: expert.value as ExpertChoice,
            wheel: wheel.source(),
            wheelPeakNm: wheel.peakNm(),
          });
          const created = await api<CreateSessionResponse>('/api/sessions', { method: 'POST', body });
          rememberGeometry(created.id, created.geometry);
          go(`/drive/${created.id}`);
        } catch (e) {
          msg.append(errorBox(`Could not create the session: ${errorText(e)}`));
          submit.disabled = false;
        }
      },
    },
    h('h1', null, 'Drive the course'),
    h('p', { class: 'muted' }, 'Steer with the arrow keys or A/D (the wheel stays where you leave it; C centres it), drag the wheel with the mouse or a finger, or use a gamepad or wheel. W/S or the triggers are throttle and brake. Space starts and pauses, H lets go of the wheel, V switches between the map and the driver\'s-eye view, G shows the expert\'s path on the road.'),
    h('div', { class: 'row' },
      h('label', null, 'Trainee', trainee),
      h('label', null, 'Course', courseSel),
      h('label', null, 'Guidance', guidance),
      h('label', null, 'Speed', speed),
      kmhLabel,
      h('label', null, 'Expert', expert),
      h('label', null, 'Seed', seed),
      h('label', null, 'Wheel', wheel.select),
    ),
    wheel.el,
    h('p', null, submit),
    msg,
  );
  const program = nextStepPanel();
  const loadSteps = () => program.load(isInstructor() ? trainee.value.trim() || undefined : undefined);
  if (isInstructor()) trainee.addEventListener('change', () => void loadSteps());
  root.append(program.el, form, h('h2', null, 'Gamepad or wheel'));
  const pad = gamepadPanel();
  root.append(pad.el);

  const steps = isInstructor() && !trainee.value.trim() ? Promise.resolve() : loadSteps();
  try {
    const courses = await listCourses();
    for (const c of courses) courseSel.append(h('option', { value: c.name }, c.name));
  } catch (e) {
    msg.append(errorBox(`Could not load the courses: ${errorText(e)}`));
  }
  await steps;
  return () => {
    pad.dispose();
    wheel.dispose();
  };
}
