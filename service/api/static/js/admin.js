// Admin writes with the API key typed in (kept in this tab's sessionStorage only, sent as X-API-Key):
// POST /v1/admin/similarity-links and POST /v1/admin/objects. After each write the graph is loaded again, so the new
// link is drawn (dashed) and the new object is listed under its category.

import { adminKey, adminHeaders, postJSON, postForm, getJSON } from './api.js';
import { el, $, clear, hideProblem, Progress, withProgress } from './dom.js';

export class AdminView {
  constructor(root, { onChanged }) {
    this.root = root;
    this.onChanged = onChanged;
    this.filled = false;
    const keyInput = $('#admin-key', root);
    $('#key-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      const key = keyInput.value.trim();
      if (key) adminKey.set(key);
      keyInput.value = '';
      this.keyState();
    });
    $('#key-forget', root).addEventListener('click', () => {
      adminKey.clear();
      this.keyState();
    });
    root.querySelectorAll('input[name=link-ends]').forEach((r) => r.addEventListener('change', () => this.ends()));
    $('#link-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      this.addLink();
    });
    $('#admin-object-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      this.addObject();
    });
    this.keyState();
    this.ends();
  }

  keyState() {
    const has = Boolean(adminKey.get());
    $('#key-state', this.root).textContent = has
      ? 'An API key is kept for this tab (sessionStorage); it is sent as X-API-Key with admin writes.'
      : 'No API key kept: admin writes will be refused.';
    $('#key-forget', this.root).disabled = !has;
  }

  ends() {
    const objects = $('#link-ends-objects', this.root).checked;
    for (const id of ['link-a', 'link-b']) {
      const input = $(`#${id}`, this.root);
      input.setAttribute('list', objects ? '' : 'category-names');
      input.placeholder = objects ? 'object key, e.g. drill/0000' : 'category, e.g. drill';
    }
  }

  /** The category lists (datalist for the link ends, select for the new object), once. */
  async show() {
    if (this.filled) return;
    try {
      const categories = await getJSON('/v1/categories');
      const names = categories.map((c) => c.name).sort();
      clear($('#category-names', this.root)).append(...names.map((n) => el('option', { value: n })));
      clear($('#object-category', this.root)).append(el('option', { value: '' }, 'choose…'),
        ...names.map((n) => el('option', { value: n }, n)));
      this.filled = true;
    } catch {
      // the forms still work with typed names
    }
  }

  async addLink() {
    const root = this.root;
    const out = $('#link-result', root);
    out.textContent = '';
    const objects = $('#link-ends-objects', root).checked;
    const pair = [$('#link-a', root).value.trim(), $('#link-b', root).value.trim()];
    const body = { kind: $('#link-kind', root).value, [objects ? 'objects' : 'categories']: pair,
      note: $('#link-note', root).value };
    const link = await withProgress({ progress: new Progress($('#link-progress', root)),
      problem: $('#link-problem', root), button: $('#link-submit', root), label: 'Adding the link' },
    () => postJSON('/v1/admin/similarity-links', body, adminHeaders()));
    if (!link) return;
    out.textContent = `Added link #${link.id} (${link.kind}): ${(link.categories || link.objects).join(' – ')}. `
      + 'The graph shows it dashed.';
    out.dataset.linkId = String(link.id);
    await this.onChanged?.();
  }

  async addObject() {
    const root = this.root;
    const out = $('#object-result', root);
    out.textContent = '';
    hideProblem($('#admin-object-problem', root));
    const form = new FormData();
    const file = $('#object-mesh', root).files[0];
    if (file) form.append('mesh', file, file.name);
    form.append('category', $('#object-category', root).value);
    form.append('units', $('#object-units', root).value);
    form.append('split', $('#object-split', root).value);
    const labels = $('#object-labels', root).value.trim();
    if (labels) form.append('labels', labels);
    const added = await withProgress({ progress: new Progress($('#admin-object-progress', root)),
      problem: $('#admin-object-problem', root), button: $('#object-submit', root), label: 'Adding the object' },
    () => postForm('/v1/admin/objects', form, adminHeaders()));
    if (!added) return;
    out.replaceChildren(`Added `, el('a', { href: `#/object/${added.key}` }, added.key),
      ` (${added.split}, ${added.faces} faces; graph version ${added.kg_version}; `
      + `${added.encoded ? 'encoded for the predictor' : 'not encoded: the touch-code model is not ready'}).`);
    await this.onChanged?.();
  }
}
