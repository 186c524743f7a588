// One object: its mesh in 3D coloured by touch code (GET /v1/objects/{key}/mesh?format=glb) with a legend (the
// renderer's colour, the part, its touch code and hand parts), its neighbours in the graph
// (GET /v1/graph/neighbours/{key}?kind=) and its grasps (POST /v1/grasps {"object": key}).

import { getJSON, postJSON, codeColours } from './api.js';
import { el, $, clear, showProblem, hideProblem, table, swatch, Progress, withProgress, fmt } from './dom.js';
import { Viewer } from './viewer.js';
import { showCandidates } from './candidates.js';

export class ObjectView {
  constructor(root) {
    this.root = root;
    this.key = null;
    this.viewer = null;
    this.problem = $('#object-problem', root);
    $('#object-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      const key = $('#object-key', root).value.trim();
      if (key) location.hash = `#/object/${key}`;
    });
    $('#neighbour-kind', root).addEventListener('change', () => this.key && this.neighbours(this.key));
    $('#object-grasp-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      this.grasp();
    });
  }

  async open(key) {
    this.key = key;
    const root = this.root;
    $('#object-key', root).value = key;
    hideProblem(this.problem);
    const content = $('#object-content', root);
    content.hidden = true;
    clear($('#object-candidates', root));
    let o;
    try {
      o = await getJSON(`/v1/objects/${key}`);
    } catch (err) {
      showProblem(this.problem, err);
      return;
    }
    if (this.key !== key) return;
    content.hidden = false;
    $('#object-title', root).textContent = `Object ${o.key}`;
    const colours = await codeColours(o.parts.map((p) => p.touch_code));
    const legend = table(['part', 'colour and touch code', 'hand parts', 'share of area'], o.parts.map((p) => [
      p.name,
      el('span', { class: 'code-cell' }, swatch(colours[p.touch_code].hex, `colour of ${p.touch_code_text}`), ' ',
        el('code', {}, p.touch_code_text)),
      colours[p.touch_code].words, `${fmt(100 * p.area_fraction, 0)} %`]), 'Legend: parts by touch code');
    legend.id = 'object-legend';
    clear($('#object-legend-box', root)).append(legend);
    const describe = o.parts.map((p) => `${p.name} ${p.touch_code_text} (${colours[p.touch_code].words})`).join('; ');
    const label = `3D view of ${o.key}, a ${o.category} (${o.split} split), coloured by touch code: ${describe}.`;
    $('#object-caption', root).textContent = `${o.category}, ${o.split} split, source ${o.source}; metres, z up. `
      + 'Drag to orbit, wheel to zoom, or use the buttons.';
    $('#object-meta', root).textContent = `category ${o.category} · ${o.split} · ${o.source} · mesh `
      + `${o.mesh_sha256.slice(0, 12)}`;
    $('#object-category-link', root).href = `#/category/${o.category}`;
    $('#object-category-link', root).textContent = `the ${o.category} category`;
    this.viewer ??= new Viewer($('#object-viewer', root), label);
    this.viewer.setLabel(label);
    const meshProblem = $('#object-mesh-problem', root);
    hideProblem(meshProblem);
    const tasks = [this.neighbours(key)];
    tasks.push(this.viewer.showGLB(o.mesh.glb).catch(async () => {
      try {
        await getJSON(o.mesh.glb);
      } catch (err) {
        showProblem(meshProblem, err);
      }
    }));
    await Promise.all(tasks);
  }

  async neighbours(key) {
    const root = this.root;
    const kind = $('#neighbour-kind', root).value;
    const list = $('#object-neighbours', root);
    const problem = $('#neighbours-problem', root);
    hideProblem(problem);
    let answer;
    try {
      answer = await getJSON(`/v1/graph/neighbours/${key}?limit=25${kind ? `&kind=${kind}` : ''}`);
    } catch (err) {
      showProblem(problem, err);
      return;
    }
    $('#neighbour-total', root).textContent = `${answer.total} known objects share a group with it`
      + ` (graph version ${answer.kg_version}); the first ${answer.neighbours.length}:`;
    clear(list).append(...answer.neighbours.map((n) => el('li', { class: n.link ? 'admin-link' : '' },
      el('a', { href: `#/object/${n.key}` }, n.key), ` — ${n.kinds.map((k) => k.replace('_', ' ')).join(', ')}`,
      n.link ? el('strong', {}, ' (admin link)') : null)));
  }

  async grasp() {
    const root = this.root;
    const box = $('#object-candidates', root);
    const k = Number($('#object-k', root).value) || 1;
    const answer = await withProgress({ progress: new Progress($('#object-grasp-progress', root)),
      problem: $('#object-grasp-problem', root), button: $('#object-grasp', root),
      label: `Synthesising ${k} grasp${k === 1 ? '' : 's'} of ${this.key}` },
    () => postJSON('/v1/grasps', { object: this.key, k }));
    if (answer) await showCandidates(box, answer, 'object');
  }
}
