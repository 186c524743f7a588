// Small DOM helpers shared by the views: element building, problem boxes, progress indicators, tables.

/** el('a', {href: '#', class: 'x'}, 'text', child) */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs || {})) {
    if (value === null || value === undefined || value === false) continue;
    if (name === 'class') node.className = value;
    else if (name === 'text') node.textContent = value;
    else if (name.startsWith('on') && typeof value === 'function') node.addEventListener(name.slice(2), value);
    else if (name === 'dataset') Object.assign(node.dataset, value);
    else node.setAttribute(name, value === true ? '' : String(value));
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

export const $ = (selector, root = document) => root.querySelector(selector);

export function clear(node) {
  node.replaceChildren();
  return node;
}

/** Show an ApiError (or any error) in a box: its title in bold, then its detail. */
export function showProblem(box, err) {
  clear(box);
  const title = err.title || err.name || 'Error';
  const detail = err.detail || err.message || String(err);
  box.append(el('strong', { class: 'problem-title' }, title), ' ', el('span', { class: 'problem-detail' }, detail));
  if (err.status) box.dataset.status = String(err.status);
  box.hidden = false;
}

export function hideProblem(box) {
  clear(box);
  delete box.dataset.status;
  box.hidden = true;
}

/** A progress indicator: an indeterminate <progress> and a status line counting seconds. */
export class Progress {
  constructor(box) {
    this.box = box;
    this.timer = null;
  }

  start(label) {
    this.stop();
    const t0 = performance.now();
    const text = el('span', { class: 'progress-text' }, `${label}…`);
    clear(this.box).append(el('progress', { 'aria-label': label }), text);
    this.box.hidden = false;
    this.box.setAttribute('aria-busy', 'true');
    this.timer = setInterval(() => {
      text.textContent = `${label}… ${((performance.now() - t0) / 1000).toFixed(0)} s`;
    }, 1000);
  }

  stop() {
    if (this.timer) clearInterval(this.timer);
    this.timer = null;
    this.box.hidden = true;
    this.box.removeAttribute('aria-busy');
    clear(this.box);
  }
}

/** Run an async action with a progress indicator and a problem box; the button is disabled meanwhile. */
export async function withProgress({ progress, problem, button, label }, action) {
  if (problem) hideProblem(problem);
  if (button) button.disabled = true;
  progress?.start(label);
  try {
    return await action();
  } catch (err) {
    if (problem) showProblem(problem, err);
    else throw err;
    return undefined;
  } finally {
    progress?.stop();
    if (button) button.disabled = false;
  }
}

export function table(headers, rows, caption) {
  return el('table', {},
    caption ? el('caption', {}, caption) : null,
    el('thead', {}, el('tr', {}, headers.map((h) => el('th', { scope: 'col' }, h)))),
    el('tbody', {}, rows.map((r) => el('tr', {}, r.map((c, i) => (i === 0 ? el('th', { scope: 'row' }, c)
      : el('td', {}, c)))))));
}

/** A colour swatch with a text alternative (the colour is never the only carrier: the code text is next to it). */
export function swatch(hex, label) {
  const node = el('span', { class: 'swatch', role: 'img', 'aria-label': label });
  node.style.backgroundColor = hex; // CSSOM, not a style attribute: the page's CSP has no 'unsafe-inline'
  return node;
}

export function fmt(x, digits = 3) {
  return Number.isFinite(x) ? x.toFixed(digits) : String(x);
}
