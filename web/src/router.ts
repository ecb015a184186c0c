//! Hash routing: `#/drive`, `#/sessions`, `#/sessions/<id>`, … Each page is
//! a function that fills a container and returns its cleanup (closing
//! sockets, stopping animation frames).

export type Cleanup = () => void;
export type Page = (root: HTMLElement, params: Record<string, string>, query: URLSearchParams) => Cleanup | void | Promise<Cleanup | void>;

interface Route {
  pattern: RegExp;
  keys: string[];
  page: Page;
}

export class Router {
  private routes: Route[] = [];
  private cleanup: Cleanup | null = null;
  private seq = 0;

  constructor(
    private readonly root: HTMLElement,
    private readonly notFound: Page,
    private readonly onNavigate: (path: string) => void = () => {},
  ) {
    window.addEventListener('hashchange', () => void this.render());
  }

  add(path: string, page: Page): this {
    const keys: string[] = [];
    const pattern = new RegExp(
      '^' + path.replace(/:([a-zA-Z_]+)/g, (_m, k: string) => (keys.push(k), '([^/]+)')) + '/?$',
    );
    this.routes.push({ pattern, keys, page });
    return this;
  }

  async render(): Promise<void> {
    const seq = ++this.seq;
    const hash = location.hash.replace(/^#/, '') || '/';
    const [path = '/', search = ''] = hash.split('?');
    this.cleanup?.();
    this.cleanup = null;
    this.root.replaceChildren();
    for (const k of Object.keys(this.root.dataset)) delete this.root.dataset[k];
    this.onNavigate(path);
    for (const r of this.routes) {
      const m = r.pattern.exec(path);
      if (!m) continue;
      const params: Record<string, string> = {};
      r.keys.forEach((k, i) => (params[k] = decodeURIComponent(m[i + 1] ?? '')));
      const c = await r.page(this.root, params, new URLSearchParams(search));
      if (seq !== this.seq) c?.(); // navigated away while loading
      else this.cleanup = c ?? null;
      return;
    }
    await this.notFound(this.root, {}, new URLSearchParams(search));
  }
}

export function go(path: string): void {
  location.hash = '#' + path;
}
