// The knowledge graph, drawn as SVG: categories as nodes (seen: circles, unseen: diamonds), placed in one cluster per
// shape group, joined by shared shape, layout and grasp-type groups (one line per pair of categories in a group,
// each kind shown or hidden on its own) and by the admins' similarity links (dashed red curves, labelled, drawn
// apart from the groups). Drag to pan, wheel or the buttons to zoom. Every node is a button: a click, or Enter on
// the focused node (arrow keys move between nodes), opens the category: parts with their touch codes in text and
// hand-part names, groups, grasp type with its pre-grasp picture, objects.

import { getJSON, getBlobURL, codeColours, categoryOfKey } from './api.js';
import { el, $, clear, showProblem, hideProblem, table, swatch } from './dom.js';

const KINDS = ['shape', 'layout', 'grasp_type'];
const KIND_LABEL = { shape: 'shape', layout: 'layout', grasp_type: 'grasp type' };
const SVG = 'http://www.w3.org/2000/svg';

function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) node.setAttribute(k, String(v));
  for (const c of children) node.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return node;
}

export class GraphView {
  constructor(root, { onOpenObject }) {
    this.root = root;
    this.onOpenObject = onOpenObject;
    this.box = $('#graph', root);
    this.summary = $('#graph-summary', root);
    this.problem = $('#graph-problem', root);
    this.select = $('#category-select', root);
    this.panel = $('#category-panel', root);
    this.loaded = false;
    this.categories = [];
    this.nodes = new Map();
    this.pregraspURL = null;
    this.view = null; // the viewBox [x, y, w, h]
    $('#graph-controls', root).addEventListener('change', () => this.applyToggles());
    this.select.addEventListener('change', () => {
      if (this.select.value) location.hash = `#/category/${this.select.value}`;
    });
    for (const [id, fn] of [['graph-zoom-in', () => this.zoom(0.8)], ['graph-zoom-out', () => this.zoom(1.25)],
      ['graph-fit', () => this.fit()]]) $(`#${id}`, root).addEventListener('click', fn);
  }

  /** Load (or reload, after an admin write) categories, groups and links, and draw them. */
  async load() {
    performance.mark('ccfg:graph-load');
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
    this.links = links;
    this._draw(categories, groups, links);
    this._fillSelect(categories);
    this._fillLinkList(links);
    this.applyToggles();
    this.loaded = true;
    this.box.dataset.state = 'ready';
    this.box.dataset.nodes = String(this.nodes.size);
    this.box.dataset.adminEdges = String(this.box.querySelectorAll('.edge.admin').length);
    performance.mark('ccfg:graph-drawn');
  }

  async _allLinks() {
    const items = [];
    for (let offset = 0; ; offset += 1000) {
      const page = await getJSON(`/v1/similarity-links?limit=1000&offset=${offset}`);
      items.push(...page.items);
      if (items.length >= page.total || !page.items.length) return items;
    }
  }

  /** Deterministic positions: one cluster per shape group (its categories on a circle, the group's name above),
   * the clusters on a grid in the ontology's order, as many columns as suit the box's shape. */
  _positions(categories, groups) {
    const shapeGroups = groups.filter((g) => g.kind === 'shape' && g.categories.length);
    const radius = (m) => (m === 1 ? 0 : 22 + 9 * m);
    const cell = 2 * Math.max(...shapeGroups.map((g) => radius(g.categories.length)), 40) + 55;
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
      labels.push({ text: g.name.replaceAll('_', ' '), x: cx, y: cy - r - 14 });
    });
    let extra = 0; // a category in no shape group (should not happen): a row below
    for (const c of categories) {
      if (!pos[c.name]) pos[c.name] = { x: (extra++) * 60, y: (Math.ceil(n / cols) + 0.5) * cell };
    }
    return { pos, labels };
  }

  _draw(categories, groups, links) {
    const { pos, labels } = this._positions(categories, groups);
    const names = new Set(categories.map((c) => c.name));
    const edges = svg('g', { class: 'edges' });
    const counts = { shape: 0, layout: 0, grasp_type: 0, admin: 0 };
    for (const g of groups) {
      if (!KINDS.includes(g.kind)) continue;
      const members = g.categories.filter((c) => pos[c]);
      for (let i = 0; i < members.length; i++) {
        for (let j = i + 1; j < members.length; j++) {
          const [a, b] = [pos[members[i]], pos[members[j]]];
          edges.append(svg('line', { class: `edge ${g.kind}`, x1: a.x, y1: a.y, x2: b.x, y2: b.y,
            'data-source': members[i], 'data-target': members[j], 'data-group': g.name }));
          counts[g.kind]++;
        }
      }
    }
    const admin = svg('g', { class: 'admin-links' });
    for (const link of links) {
      const ends = link.categories || link.objects.map(categoryOfKey);
      if (!names.has(ends[0]) || !names.has(ends[1])) continue;
      const [a, b] = [pos[ends[0]], pos[ends[1]]];
      // a curve bowed to one side, so that it stands apart from the straight group lines
      const [mx, my] = [(a.x + b.x) / 2, (a.y + b.y) / 2];
      const len = Math.hypot(b.x - a.x, b.y - a.y) || 1;
      const bow = Math.min(60, 0.25 * len) + 12 * (counts.admin % 3);
      const [cx, cy] = [mx - ((b.y - a.y) / len) * bow, my + ((b.x - a.x) / len) * bow];
      const what = link.categories ? 'categories' : `objects ${link.objects.join(' – ')}`;
      admin.append(svg('path', { class: 'edge admin', d: `M${a.x},${a.y} Q${cx},${cy} ${b.x},${b.y}`,
        'data-link-id': link.id, 'data-source': ends[0], 'data-target': ends[1], 'data-kind': link.kind },
      svg('title', {}, `admin ${KIND_LABEL[link.kind]} link #${link.id}: ${ends.join(' – ')} (${what})`
        + `${link.note ? `: ${link.note}` : ''}`)),
      svg('text', { class: 'edge-label admin', x: (mx + cx) / 2, y: (my + cy) / 2 - 3, 'text-anchor': 'middle',
        'data-link-id': link.id }, `admin ${KIND_LABEL[link.kind]}`));
      counts.admin++;
    }
    const groupLabels = svg('g', { class: 'group-labels', 'aria-hidden': 'true' },
      ...labels.map((l) => svg('text', { x: l.x, y: l.y, 'text-anchor': 'middle' }, l.text)));
    const nodes = svg('g', { class: 'nodes', role: 'group', 'aria-label': 'categories' });
    this.nodes = new Map();
    const ordered = [...categories].sort((a, b) => a.name.localeCompare(b.name));
    for (const c of ordered) {
      const p = pos[c.name];
      const label = c.name.replaceAll('_', ' ');
      const mark = c.split === 'unseen'
        ? svg('rect', { x: -7, y: -7, width: 14, height: 14, transform: 'rotate(45)', class: 'mark' })
        : svg('circle', { r: 8, class: 'mark' });
      const node = svg('g', { class: `node ${c.split}${c.origin === 'api' ? ' api' : ''}`, tabindex: -1,
        role: 'button', transform: `translate(${p.x},${p.y})`, 'data-category': c.name,
        'aria-label': `${label}: ${c.split} category, ${KIND_LABEL.shape} group ${c.shape_group.replaceAll('_', ' ')}`
          + `, layout group ${c.layout_group.replaceAll('_', ' ')}, grasp type ${c.grasp_type}`
          + `${c.origin === 'api' ? ', made by an admin' : ''}` },
      mark, svg('text', { y: 19, 'text-anchor': 'middle' }, label));
      node.addEventListener('click', () => { location.hash = `#/category/${c.name}`; });
      node.addEventListener('keydown', (ev) => this._key(ev, c.name));
      nodes.append(node);
      this.nodes.set(c.name, node);
    }
    const first = this.nodes.get(this.selected) || this.nodes.values().next().value;
    if (first) first.setAttribute('tabindex', '0');
    const xs = Object.values(pos).map((p) => p.x);
    const ys = [...Object.values(pos).map((p) => p.y), ...labels.map((l) => l.y)];
    const pad = 30;
    this.bounds = [Math.min(...xs) - pad - 30, Math.min(...ys) - pad, Math.max(...xs) - Math.min(...xs) + 2 * pad + 60,
      Math.max(...ys) - Math.min(...ys) + 2 * pad + 20];
    this.canvas = svg('svg', { class: 'graph-svg', role: 'presentation', preserveAspectRatio: 'xMidYMid meet' },
      edges, admin, groupLabels, nodes);
    this.box.replaceChildren(this.canvas);
    this.counts = counts;
    this.fit();
    this._panZoom();
    if (this.selected) this.selectNode(this.selected);
  }

  _key(ev, name) {
    const order = [...this.nodes.keys()];
    const i = order.indexOf(name);
    const step = { ArrowRight: 1, ArrowDown: 1, ArrowLeft: -1, ArrowUp: -1, Home: -i, End: order.length - 1 - i }[ev.key];
    if (ev.key === 'Enter' || ev.key === ' ') {
      ev.preventDefault();
      location.hash = `#/category/${name}`;
    } else if (step !== undefined) {
      ev.preventDefault();
      this._focusNode(order[(i + step + order.length) % order.length]);
    }
  }

  _focusNode(name) {
    for (const [n, node] of this.nodes) node.setAttribute('tabindex', n === name ? '0' : '-1');
    this.nodes.get(name)?.focus();
  }

  selectNode(name) {
    this.selected = name;
    for (const [n, node] of this.nodes) {
      node.classList.toggle('selected', n === name);
      if (n === name) node.setAttribute('aria-pressed', 'true');
      else node.removeAttribute('aria-pressed');
    }
    if (name && this.nodes.has(name)) {
      for (const [n, node] of this.nodes) node.setAttribute('tabindex', n === name ? '0' : '-1');
    }
  }

  fit() {
    this.view = [...this.bounds];
    this._setView();
  }

  zoom(factor, cx, cy) {
    const [x, y, w, h] = this.view;
    const px = cx ?? x + w / 2;
    const py = cy ?? y + h / 2;
    const f = Math.min(Math.max(factor, this.bounds[2] / 20 / w), (this.bounds[2] * 3) / w);
    this.view = [px - (px - x) * f, py - (py - y) * f, w * f, h * f];
    this._setView();
  }

  _setView() {
    this.canvas?.setAttribute('viewBox', this.view.map((v) => v.toFixed(1)).join(' '));
  }

  /** Pointer drag pans, the wheel zooms about the pointer. */
  _panZoom() {
    const c = this.canvas;
    const toView = (ev) => {
      const r = c.getBoundingClientRect();
      const [x, y, w, h] = this.view;
      const s = Math.max(w / r.width, h / r.height); // 'meet': one scale, centred
      return [x + (ev.clientX - r.left - (r.width - w / s) / 2) * s, y + (ev.clientY - r.top - (r.height - h / s) / 2) * s, s];
    };
    c.addEventListener('wheel', (ev) => {
      ev.preventDefault();
      const [px, py] = toView(ev);
      this.zoom(ev.deltaY > 0 ? 1.15 : 1 / 1.15, px, py);
    }, { passive: false });
    let drag = null;
    c.addEventListener('pointerdown', (ev) => {
      if (ev.target.closest('.node')) return;
      drag = { x: ev.clientX, y: ev.clientY, view: [...this.view], s: toView(ev)[2] };
      c.setPointerCapture(ev.pointerId);
    });
    c.addEventListener('pointermove', (ev) => {
      if (!drag) return;
      this.view = [drag.view[0] - (ev.clientX - drag.x) * drag.s, drag.view[1] - (ev.clientY - drag.y) * drag.s,
        drag.view[2], drag.view[3]];
      this._setView();
    });
    const end = () => { drag = null; };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', end);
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
    if (!this.canvas) return;
    const on = new Set(this._checkedKinds());
    for (const kind of [...KINDS, 'admin']) this.canvas.classList.toggle(`hide-${kind}`, !on.has(kind));
    const shown = [...KINDS, 'admin'].filter((k) => on.has(k)).reduce((s, k) => s + this.counts[k], 0);
    const n = this.nodes.size;
    const unseen = this.categories.filter((c) => c.split === 'unseen').length;
    const part = (k) => `${on.has(k) ? this.counts[k] : 0} ${KIND_LABEL[k] || k}`;
    const text = `${n} categories (${n - unseen} seen, ${unseen} unseen), grouped by shape group; `
      + `${shown} links shown: ${part('shape')}, ${part('layout')}, ${part('grasp_type')}, ${part('admin')}.`;
    this.summary.textContent = text;
    this.box.setAttribute('aria-label', `Knowledge graph: ${text} Tab to the nodes (arrow keys move between them, `
      + 'Enter opens one), or use the category list.');
    this.box.dataset.edgesShown = String(shown);
  }

  /** Open a category's panel (parts, touch codes, groups, grasp type, pre-grasp picture, objects). */
  async openCategory(name) {
    if (!this.loaded) await this.load();
    this.selectNode(name);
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
      ...(objects.total > objects.items.length ? [el('p', {}, `… and ${objects.total - objects.items.length} more`)]
        : []));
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
    this.selectNode(null);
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
