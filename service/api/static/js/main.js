// The page: four views behind hash routes (#/graph, #/category/NAME, #/object/KEY, #/try, #/admin) and the
// service's readiness in the header (GET /health, GET /readyz).

import { request } from './api.js';
import { $ } from './dom.js';
import { GraphView } from './graph.js';

const views = {};
let graph = null;
const lazy = {};

/** The other views' modules load on first use (the graph is what the page opens with). */
async function view(name) {
  if (!lazy[name]) {
    const root = $(`#view-${name}`);
    lazy[name] = (async () => {
      if (name === 'object') return new (await import('./object.js')).ObjectView(root);
      if (name === 'try') return new (await import('./tryit.js')).TryView(root, { onReadiness: readiness });
      return new (await import('./admin.js')).AdminView(root, { onChanged: () => graph.load() });
    })();
  }
  return lazy[name];
}

function showView(name) {
  document.querySelectorAll('main > .view').forEach((s) => { s.hidden = s.id !== `view-${name}`; });
  document.querySelectorAll('nav a[data-nav]').forEach((a) => {
    if (a.dataset.nav === name) a.setAttribute('aria-current', 'page');
    else a.removeAttribute('aria-current');
  });
  document.body.dataset.view = name;
}

async function route(userNavigation) {
  const hash = decodeURIComponent(location.hash.replace(/^#\/?/, ''));
  const [head, ...rest] = hash.split('/');
  const arg = rest.join('/');
  const name = { '': 'graph', graph: 'graph', category: 'graph', object: 'object', try: 'try', admin: 'admin' }[head]
    || 'graph';
  showView(name);
  if (userNavigation) $(`#view-${name} h2`)?.focus();
  if (name === 'graph') {
    if (head === 'category' && arg) await graph.openCategory(arg);
    else graph.closeCategory();
    return;
  }
  const v = await view(name);
  views[name] = v;
  if (name === 'object' && arg) await v.open(arg);
  if (name === 'try' || name === 'admin') await v.show();
}

async function readiness() {
  const line = $('#readiness');
  let text = '';
  try {
    const health = await (await request('/health')).json();
    text = `service up · graph version ${health.kg_version} · ${health.database}`;
    line.dataset.health = 'ok';
    if (health.warnings?.length) line.title = health.warnings.join('\n');
  } catch (err) {
    line.textContent = `service not reachable: ${err.title}: ${err.detail}`;
    line.dataset.health = 'down';
    return;
  }
  try {
    await request('/readyz');
    line.dataset.ready = 'yes';
    line.textContent = `${text} · ready`;
  } catch (err) {
    line.dataset.ready = 'no';
    line.textContent = `${text} · not ready: ${String(err.detail).replace(/^model not ready: /, '')}`;
    line.title = `GET /readyz: ${err.title}: ${err.detail}`;
  }
}

async function start() {
  graph = new GraphView($('#view-graph'), {});
  window.addEventListener('hashchange', () => route(true));
  await graph.load();
  await route(false);
  document.body.dataset.ready = 'true';
  readiness();
}

start();
