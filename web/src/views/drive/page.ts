//! `#/drive` (set up a session) and `#/drive/<id>` (drive it).

import type { Page } from '../../router';
import { setupView } from './setup';
import { sessionView } from './session';

export const drivePage: Page = (root, params) => (params.id ? sessionView(root, params.id) : setupView(root));
