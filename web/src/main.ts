//! Entry point: signs the user in (`/api/me`, token from localStorage when
//! the server runs with tokens), draws the role-aware navigation and routes.

import './styles.css';
import 'uplot/dist/uPlot.min.css';
import { errorText, getToken, setToken } from './api/client';
import { currentUser, forgetMe, isInstructor, loadMe, needsSignIn } from './app';
import { h, setChildren, errorBox } from './lib/dom';
import { Router, go } from './router';
import { drivePage } from './views/drive/page';
import { sessionsPage } from './views/sessions';
import { reviewPage } from './views/review';
import { livePage } from './views/live';
import { progressPage } from './views/progress';
import { runsPage, runPage } from './views/runs';
import { programPage, programsPage } from './views/programs';
import { signInPage } from './views/signin';

const root = document.getElementById('app') as HTMLElement;
const nav = document.getElementById('nav') as HTMLElement;
const who = document.getElementById('who') as HTMLElement;

function drawNav(path: string): void {
  const me = currentUser();
  const link = (href: string, label: string) =>
    h('a', { href: '#' + href, class: path === href || path.startsWith(href + '/') ? 'active' : null }, label);
  const items = me
    ? [
        link('/drive', 'Drive'),
        link('/sessions', isInstructor() ? 'Sessions' : 'My sessions'),
        link('/progress', 'Progress'),
        isInstructor() ? link('/programs', 'Programs') : null,
        link('/runs', 'Automated runs'),
      ]
    : [];
  setChildren(nav, items);
  setChildren(
    who,
    me ? h('span', { class: 'badge', title: 'signed in' }, `${me.name} · ${me.role}`) : null,
    getToken()
      ? h('button', { class: 'link', onclick: () => { setToken(null); forgetMe(); go('/signin'); void start(); } }, 'Sign out')
      : null,
  );
}

const router = new Router(
  root,
  (r) => void r.append(h('h1', null, 'Not found'), h('p', null, 'No page at this address. '), h('a', { href: '#/' }, 'Home')),
  drawNav,
);

router
  .add('/', () => go(isInstructor() ? '/sessions' : '/drive'))
  .add('/signin', signInPage(async () => { await start(); go('/'); }))
  .add('/drive', drivePage)
  .add('/drive/:id', drivePage)
  .add('/sessions', sessionsPage)
  .add('/sessions/:id', reviewPage)
  .add('/live/:id', livePage)
  .add('/progress', progressPage)
  .add('/progress/:trainee', progressPage)
  .add('/programs', programsPage)
  .add('/programs/:id', programPage)
  .add('/runs', runsPage)
  .add('/runs/:id', runPage);

async function start(): Promise<void> {
  try {
    await loadMe();
  } catch (e) {
    forgetMe();
    if (needsSignIn(e)) {
      if (!location.hash.startsWith('#/signin')) location.hash = '#/signin';
    } else {
      drawNav('');
      setChildren(root, h('h1', null, 'drivecoach'), errorBox(`Cannot start: ${errorText(e)}`));
      return;
    }
  }
  await router.render();
}

void start();
