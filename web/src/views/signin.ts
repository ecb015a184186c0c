//! Token entry for servers that run with tokens. The token stays in this
//! browser's localStorage and goes out as a bearer header only: WebSockets
//! open with a single-use ticket, downloads are fetched with the header.

import { errorText, getToken, setToken } from '../api/client';
import { loadMe } from '../app';
import { h, errorBox } from '../lib/dom';
import type { Page } from '../router';

export function signInPage(onSignedIn: () => Promise<void>): Page {
  return (root) => {
    const input = h('input', { type: 'password', name: 'token', autocomplete: 'current-password', placeholder: 'access token', required: true, value: getToken() ?? '' });
    const msg = h('div');
    const form = h(
      'form',
      {
        class: 'card narrow',
        onsubmit: async (ev: Event) => {
          ev.preventDefault();
          msg.replaceChildren();
          setToken(input.value.trim() || null);
          try {
            const me = await loadMe();
            msg.append(h('p', { class: 'ok' }, `Signed in as ${me.name} (${me.role}).`));
            await onSignedIn();
          } catch (e) {
            setToken(null);
            msg.append(errorBox(`Sign-in failed: ${errorText(e)}`));
          }
        },
      },
      h('h1', null, 'Sign in'),
      h('p', { class: 'muted' }, 'This server asks for an access token. Your instructor gives you one.'),
      h('label', null, 'Token ', input),
      h('button', { type: 'submit', class: 'primary' }, 'Sign in'),
      msg,
    );
    root.append(form);
    input.focus();
  };
}
