// The knowledge graph: categories as nodes (seen / unseen), joined by shared shape, layout and grasp-type groups
// (one edge per pair of categories in a group, each kind toggled on its own) and by the admins' similarity links
// (drawn dashed, apart from the groups). A click (or the category list, for the keyboard) opens the category:
// parts with their touch codes in text and hand-part names, groups, grasp type with its pre-grasp picture, objects.

import cytoscape from '../vendor/cytoscape.esm.min.js';
import { getJSON, getBlobURL, codeColours, categoryOfKey } from './api.js';
import { el, $, clear, showProblem, hideProblem, table, swatch } from './dom.js';

const KINDS = ['shape', 'layout', 'grasp_type'];
const KIND_LABEL = { shape: 'shape', layout: 'layout', grasp_type: 'grasp type' };
const STYLE = [
  { selector: 'node', style: {
    label: 'data(label)', 'font-size': 9, 'text-valign': 'bottom', 'text-margin-y': 2, width: 16, height: 16,
    'background-color': '#1f77b4', 'border-width': 1, 'border-color': '#123', color: '#222',
    'text-background-color': '#fff', 'text-background-opacity': 0.7, 'text-background-padding': 1 } },
  { selector: 'node.unseen', style: { 'background-color': '#ff7f0e', shape: 'diamond', width: 18, height: 18 } },
  { selector: 'node.api', style: { 'border-width': 3, 'border-color': '#7b2cbf' } },
  { selector: 'node:selected', style: { 'border-width': 4, 'border-color': '#d62728', 'font-weight': 'bold' } },
  { selector: 'edge', style: { width: 1, opacity: 0.45, 'curve-style': 'haystack' } }, // straight, the fastest
  { selector: 'edge.shape', style: { 'line-color': '#2a9d8f' } },
  { selector: 'edge.layout', style: { 'line-color': '#e9c46a' } },
  { selector: 'edge.grasp_type', style: { 'line-color': '#8d99ae' } },
  { selector: 'edge.admin', style: {
    'line-color': '#d62728', 'line-style': 'dashed', width: 3, opacity: 0.95, label: 'data(label)', 'font-size': 8,
    color: '#a00', 'text-background-color': '#fff', 'text-background-opacity': 0.8, 'text-rotation': 'autorotate',
    'text-margin-y': -7, 'curve-style': 'unbundled-bezier',
    'control-point-distances': 30, 'control-point-weights': 0.5, 'z-index': 10 } },
  { selector: 'node.grouplabel', style: {
    'background-opacity': 0, 'border-width': 0, width: 1, height: 1, 'font-size': 10, 'font-style': 'italic',
    color: '#2a7d73', 'text-valign': 'center', events: 'no', 'text-background-opacity': 0 } },
  { selector: '.hidden', style: { display: 'none' } },
];

export class GraphView {
  constructor(root, { onOpenObject }) {
    this.root = root;
    this.onOpenObject = onOpenObject;
    this.box = $('#graph', root);
    this.summary = $('#graph-summary', root);
    this.problem = $('#graph-problem', root);
    this.select = $('#category-select', root);
    this.panel = $('#category-panel', root);
    this.cy = null;
    this.categories = [];
    this.pregraspURL = null;
    $('#graph-controls', root).addEventListener('change', () => this.applyToggles());
    // the canvas caches where it is on the page: tell it when something above it changes size
    new ResizeObserver(() => this.cy?.resize()).observe(document.querySelector('header'));
    // drawn while hidden (an admin write reloads it from another view): fit it once it has a size
    new ResizeObserver(() => {
      if (!this.cy || !this.box.clientWidth) return;
      this.cy.resize();
      if (this.needsFit) {
        this.needsFit = false;
        this.cy.fit(undefined, 12);
      }
    }).observe(this.box);
    this.select.addEventListener('change', () => {
      if (this.select.value) location.hash = `#/category/${this.select.value}`;
    });
  }

  /** Load (or reload, after an admin write) categories, groups and links, and draw them. */
  async load() {
    hideProblem(this.problem);
    let categories, groups, links;
    try {
      [categories, groups, links] = await Promise.all([
        getJSON('/v1/categories'), getJSON('/v1/groups'), this._allLinks()]);
    } catch (err) {
      showProblem(this.problem, err);
      this.box.dataset.state = 'error';
      return;
    }
    performance.mark('ccfg:graph-data');
    this.categories = categories;
    const { pos, labels } = this._positions(categories, groups);
    const elements = [...labels];
    for (const c of categories) {
      elements.push({ group: 'nodes', data: { id: c.name, label: c.name.replaceAll('_', ' '), split: c.split },
        classes: `category ${c.split}${c.origin === 'api' ? ' api' : ''}`, position: pos[c.name] });
    }
    // one edge per pair of categories sharing a group; a kind's edges are made when it is first shown
    this.groupEdges = Object.fromEntries(KINDS.map((k) => [k, []]));
    for (const g of groups) {
      const members = g.categories;
      for (let i = 0; i < members.length; i++) {
        for (let j = i + 1; j < members.length; j++) {
          this.groupEdges[g.kind]?.push({ group: 'edges', data: { id: `${g.kind}:${g.name}:${members[i]}:${members[j]}`,
            source: members[i], target: members[j], kind: g.kind, group: g.name }, classes: g.kind });
        }
      }
    }
    this.added = new Set(this._checkedKinds());
    for (const kind of this.added) elements.push(...(this.groupEdges[kind] || []));
    const names = new Set(categories.map((c) => c.name));
    this.links = links;
    for (const link of links) {
      const ends = link.categories || link.objects.map(categoryOfKey);
      if (!names.has(ends[0]) || !names.has(ends[1])) continue;
      const what = link.categories ? 'categories' : `objects ${link.objects.join(' – ')}`;
      elements.push({ group: 'edges', data: { id: `admin:${link.id}`, source: ends[0], target: ends[1],
        kind: link.kind, linkId: link.id, label: `admin ${KIND_LABEL[link.kind]}`, what }, classes: 'admin' });
    }
    this._fillSelect(categories);
    this._fillLinkList(links);
    const selected = this.cy?.$('node:selected').id();
    if (this.cy) this.cy.destroy();
    performance.mark('ccfg:graph-elements');
    this.cy = cytoscape({ container: this.box, elements, style: STYLE, layout: { name: 'preset', padding: 12 },
      minZoom: 0.2, maxZoom: 4, boxSelectionEnabled: false, autoungrabify: true });
    this.needsFit = !this.box.clientWidth;
    performance.mark('ccfg:graph-cy');
    this.cy.on('tap', 'node.category', (ev) => { location.hash = `#/category/${ev.target.id()}`; });
    this.cy.on('tap', 'edge.admin', (ev) => {
      this.summary.textContent = `Admin link #${ev.target.data('linkId')} (${KIND_LABEL[ev.target.data('kind')]}): `
        + `${ev.target.data('what') === 'categories' ? `${ev.target.source().id()} – ${ev.target.target().id()}`
          : ev.target.data('what')}`;
    });
    if (selected) this.cy.$id(selected).select();
    this.applyToggles();
    this.box.dataset.state = 'ready';
    performance.mark('ccfg:graph-drawn');
    this.box.dataset.nodes = String(this.cy.nodes('.category').length);
    this.box.dataset.adminEdges = String(this.cy.edges('.admin').length);
    window.ccfgGraph = this.cy; // for the browser tests and the curious
  }

  async _allLinks() {
    const items = [];
    for (let offset = 0; ; offset += 1000) {
      const page = await getJSON(`/v1/similarity-links?limit=1000&offset=${offset}`);
      items.push(...page.items);
      if (items.length >= page.total || !page.items.length) return items;
    }
  }

  /** Deterministic, instant positions: one cluster per shape group (categories on a small circle, the group's
   * name above it), the clusters on a grid in the ontology's order; layout, grasp-type and admin links run between. */
  _positions(categories, groups) {
    const shapeGroups = groups.filter((g) => g.kind === 'shape' && g.categories.length);
    const radius = (m) => (m === 1 ? 0 : 22 + 9 * m);
    const cell = 2 * Math.max(...shapeGroups.map((g) => radius(g.categories.length)), 40) + 55;
    // as many columns as make the grid's shape closest to the box's (wide screens: 4-5, a phone: 3)
    const aspect = (this.box.clientWidth || 740) / (this.box.clientHeight || 560);
    const n = shapeGroups.length;
    let cols = 1;
    for (let c = 1, best = Infinity; c <= n; c++) {
      const miss = Math.abs(Math.log(c / (Math.ceil(n / c) * 0.9) / aspect));
      if (miss < best) [best, cols] = [miss, c];
    }
    const pos = {};
    const labels = [];
    shapeGroups.forEach((g, k) => {
      const cx = (k % cols) * cell;
      const cy = Math.floor(k / cols) * cell * 0.9;
      const m = g.categories.length;
      const r = radius(m);
      g.categories.forEach((name, i) => {
        const a = -Math.PI / 2 + (2 * Math.PI * i) / m;
        pos[name] = { x: cx + r * Math.cos(a), y: cy + 8 + r * Math.sin(a) };
      });
      labels.push({ group: 'nodes', data: { id: `group:${g.name}`, label: g.name.replaceAll('_', ' ') },
        classes: 'grouplabel', position: { x: cx, y: cy - r - 12 }, selectable: false, grabbable: false });
    });
    let extra = 0; // a category in no shape group (should not happen): a row below
    for (const c of categories) {
      if (!pos[c.name]) pos[c.name] = { x: (extra++) * 60, y: (Math.ceil(shapeGroups.length / cols) + 0.5) * cell };
    }
    return { pos, labels };
  }

  _category(name) {
    return this.categories.find((c) => c.name === name);
  }

  _fillSelect(categories) {
    const current = this.select.value;
    clear(this.select).append(el('option', { value: '' }, 'choose…'),
      ...[...categories].sort((a, b) => a.name.localeCompare(b.name)).map((c) => el('option', { value: c.name },
        `${c.name} (${c.split})`)));
    this.select.value = current;
  }

  _fillLinkList(links) {
    const list = $('#admin-link-list', this.root);
    $('#admin-link-count', this.root).textContent = String(links.length);
    clear(list).append(...(links.length ? links.map((l) => el('li', { dataset: { linkId: String(l.id) } },
      `#${l.id} ${KIND_LABEL[l.kind]}: ${(l.categories || l.objects).join(' – ')}`
      + `${l.categories ? ' (categories)' : ' (objects)'}${l.note ? ` — ${l.note}` : ''}`))
      : [el('li', {}, 'none yet')]));
  }

  _checkedKinds() {
    return [...$('#graph-controls', this.root).querySelectorAll('input[name=kind]:checked')].map((i) => i.value);
  }

  applyToggles() {
    if (!this.cy) return;
    const on = new Set(this._checkedKinds());
    this.cy.batch(() => {
      for (const kind of KINDS) {
        if (on.has(kind) && !this.added.has(kind)) {
          this.cy.add(this.groupEdges[kind]);
          this.added.add(kind);
        }
        this.cy.edges(`.${kind}`).toggleClass('hidden', !on.has(kind));
      }
      this.cy.edges('.admin').toggleClass('hidden', !on.has('admin'));
    });
    const shown = this.cy.edges().filter((e) => !e.hasClass('hidden'));
    const count = (sel) => shown.filter(sel).length;
    const unseen = this.cy.nodes('.unseen').length;
    const n = this.cy.nodes('.category').length;
    const text = `${n} categories (${n - unseen} seen, ${unseen} unseen), grouped by shape group; `
      + `${shown.length} links shown: ${count('.shape')} shape, ${count('.layout')} layout, `
      + `${count('.grasp_type')} grasp type, ${count('.admin')} admin.`;
    this.summary.textContent = text;
    this.box.setAttribute('aria-label', `Knowledge graph: ${text} Use the category list to open one.`);
    this.box.dataset.edgesShown = String(shown.length);
  }

  /** Open a category's panel (parts, touch codes, groups, grasp type, pre-grasp picture, objects). */
  async openCategory(name) {
    if (!this.cy) await this.load();
    this.cy?.$('node:selected').unselect();
    this.cy?.$id(name).select();
    this.select.value = name;
    const panel = this.panel;
    panel.dataset.category = name;
    panel.dataset.state = 'loading';
    const body = $('#category-body', panel);
    const problem = $('#category-problem', panel);
    hideProblem(problem);
    clear(body);
    $('#category-title', panel).textContent = name.replaceAll('_', ' ');
    let c, gt, objects;
    try {
      [c, objects] = await Promise.all([getJSON(`/v1/categories/${encodeURIComponent(name)}`),
        getJSON(`/v1/objects?category=${encodeURIComponent(name)}&limit=60`)]);
      gt = await getJSON(`/v1/grasp-types/${encodeURIComponent(c.grasp_type)}`);
    } catch (err) {
      showProblem(problem, err);
      panel.dataset.state = 'error';
      return;
    }
    const colours = await codeColours(c.parts.map((p) => p.touch_code));
    const parts = table(['part', 'touch code', 'hand parts'], c.parts.map((p) => [
      `${p.name}${p.required ? '' : ' (optional)'}`,
      el('span', { class: 'code-cell' }, swatch(colours[p.touch_code].hex, `colour of ${p.touch_code_text}`), ' ',
        el('code', {}, p.touch_code_text)),
      colours[p.touch_code].words]), 'Parts and their touch codes (ttt,iii,mmm,rrr,lll,p)');
    parts.id = 'category-parts';
    const picture = el('figure', { class: 'pregrasp' });
    const fingerText = gt.finger_groups.map((g) => `${g.fingers.join('+')}: ${g.action}`).join('; ');
    body.append(
      el('p', {}, el('strong', {}, c.split === 'unseen' ? 'Unseen' : 'Seen'), ` category (${c.parent}), `
        + `longest extent ${c.size_m[0]}–${c.size_m[1]} m${c.origin === 'api' ? '; made by an admin' : ''}.`),
      parts,
      el('dl', { class: 'facts' },
        el('dt', {}, 'shape group'), el('dd', {}, c.shape_group.replaceAll('_', ' ')),
        el('dt', {}, 'layout group'), el('dd', {}, c.layout_group.replaceAll('_', ' ')),
        el('dt', {}, 'grasp type'), el('dd', {}, `${gt.name} (${gt.opposition} opposition): ${gt.summary}`),
        el('dt', {}, 'finger groups'), el('dd', {}, fingerText)),
      picture,
      el('h4', {}, `Objects (${objects.total})`),
      el('ul', { class: 'object-list', id: 'category-objects' }, objects.items.map((o) => el('li', {},
        el('a', { href: `#/object/${o.key}`, onclick: () => this.onOpenObject?.(o.key) }, o.key),
        ` (${o.split}, ${o.source})`))),
      objects.total > objects.items.length ? el('p', {}, `… and ${objects.total - objects.items.length} more`) : null);
    panel.dataset.state = 'ready';
    // the pre-grasp picture is drawn by a worker on first request: it comes last, with its own error box
    const pictureProblem = el('div', { class: 'problem', role: 'alert', hidden: true });
    picture.append(el('p', { class: 'muted' }, 'drawing the pre-grasp picture…'));
    try {
      const url = await getBlobURL(gt.pregrasp_picture);
      if (this.pregraspURL) URL.revokeObjectURL(this.pregraspURL);
      this.pregraspURL = url;
      clear(picture).append(el('img', { src: url, id: 'pregrasp-img',
        alt: `The Shadow hand in the ${gt.name} pre-grasp, palm and side views, fingers coloured by finger group: `
          + fingerText }), el('figcaption', {}, `Pre-grasp of the ${gt.name} grasp type`));
    } catch (err) {
      clear(picture).append(pictureProblem);
      showProblem(pictureProblem, err);
    }
  }

  closeCategory() {
    this.cy?.$('node:selected').unselect();
    if (!this.panel.dataset.category) return;
    delete this.panel.dataset.category;
    delete this.panel.dataset.state;
    this.select.value = '';
    $('#category-title', this.panel).textContent = 'No category open';
    clear($('#category-body', this.panel)).append(el('p', { class: 'muted' }, 'Click a category in the graph, or '
      + 'choose one above, to see its parts and touch codes, its groups, its grasp type with the pre-grasp picture, '
      + 'and its objects.'));
  }
}
