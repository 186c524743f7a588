// Try it: a mesh (uploaded, or a test object's PLY) -> POST /v1/touch-codes -> the predicted touch code per point
// in 3D beside the explanation (the known objects and relations it came from), then "Grasp" -> POST /v1/grasps with
// the same mesh (no category: the predictor's codes) -> the ranked candidates as GLB scenes.

import { getJSON, postForm, request, codeColours } from './api.js';
import { el, $, clear, hideProblem, table, swatch, Progress, withProgress, fmt } from './dom.js';
import { Viewer } from './viewer.js';
import { showCandidates } from './candidates.js';

export class TryView {
  constructor(root, { onReadiness }) {
    this.root = root;
    this.onReadiness = onReadiness;
    this.mesh = null;
    this.viewer = null;
    this.loadedObjects = false;
    this.progress = new Progress($('#try-progress', root));
    this.graspProgress = new Progress($('#try-grasp-progress', root));
    $('#try-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      this.predict();
    });
    $('#try-grasp-form', root).addEventListener('submit', (ev) => {
      ev.preventDefault();
      this.grasp();
    });
    $('#try-file', root).addEventListener('change', () => {
      if ($('#try-file', root).files.length) $('#try-object', root).value = '';
    });
    $('#try-object', root).addEventListener('change', () => {
      if ($('#try-object', root).value) $('#try-file', root).value = '';
    });
  }

  /** Fill the test-object list (once). */
  async show() {
    if (this.loadedObjects) return;
    this.loadedObjects = true;
    const select = $('#try-object', this.root);
    try {
      const page = await getJSON('/v1/objects?split=test&limit=1000');
      select.append(...page.items.map((o) => el('option', { value: o.key }, o.key)));
    } catch {
      this.loadedObjects = false; // tried again next time; the list stays empty meanwhile
    }
  }

  async _chosenMesh() {
    const file = $('#try-file', this.root).files[0];
    if (file) return file;
    const key = $('#try-object', this.root).value;
    if (!key) throw { title: 'No object', detail: 'choose a mesh file or a test object first' };
    const blob = await (await request(`/v1/objects/${key}/mesh?format=ply`)).blob();
    return new File([blob], `${key.replace('/', '_')}.ply`, { type: 'application/x-ply' });
  }

  _form(extra = {}) {
    const form = new FormData();
    form.append('mesh', this.mesh, this.mesh.name);
    const units = $('#try-units', this.root).value;
    if (units !== 'auto') form.append('units', units);
    for (const [k, v] of Object.entries(extra)) form.append(k, String(v));
    return form;
  }

  async predict() {
    const root = this.root;
    const result = $('#try-result', root);
    const answer = await withProgress({ progress: this.progress, problem: $('#try-problem', root),
      button: $('#try-predict', root), label: 'Predicting touch codes' }, async () => {
      result.hidden = true;
      this.mesh = await this._chosenMesh();
      return postForm('/v1/touch-codes', this._form());
    });
    if (!answer) {
      if ($('#try-problem', root).dataset.status === '503') this.onReadiness?.();
      return;
    }
    await this.showAnswer(answer);
  }

  async showAnswer(a) {
    const root = this.root;
    const result = $('#try-result', root);
    result.hidden = false;
    clear($('#try-candidates', root));
    hideProblem($('#try-grasp-problem', root));
    const codes = [...new Set([...a.codes, ...a.parts.map((p) => p.code)])];
    const colours = await codeColours(codes);
    const name = a.input?.name || this.mesh?.name || 'the mesh';
    const describe = a.parts.map((p) => `${p.code_text} (${colours[p.code].words}) on ${p.points} points`).join('; ');
    const label = `Predicted touch codes of ${name}, ${a.n_points} points coloured by code: ${describe}. `
      + `Grasp type ${a.grasp_type}.`;
    this.viewer ??= new Viewer($('#try-viewer', root), label);
    this.viewer.setLabel(label);
    $('#try-caption', root).textContent = `${name}: ${a.n_points} points in its own frame (metres; units `
      + `${a.input?.units || a.units}${a.input?.units_how ? `, ${a.input.units_how}` : ''}).`;
    await this.viewer.showPoints(a.points_m, a.codes.map((c) => colours[c].hex));
    const parts = table(['part', 'colour and touch code', 'hand parts', 'points'], a.parts.map((p) => [
      `#${p.id}`, el('span', { class: 'code-cell' }, swatch(colours[p.code].hex, `colour of ${p.code_text}`), ' ',
        el('code', {}, p.code_text)), colours[p.code].words, String(p.points)]),
    'Legend: predicted parts by touch code');
    parts.id = 'try-parts';
    const groups = table(['relation', 'group', 'probability', 'from'], Object.entries(a.groups).map(([kind, g]) => [
      kind.replace('_', ' '), g.group.replaceAll('_', ' '), `${fmt(100 * g.probability, 0)} %`, g.source]),
    'Predicted groups');
    const explanation = el('ol', { id: 'try-explanation', class: 'explanation' }, a.explanation.map((c) => el('li', {},
      el('a', { href: `#/object/${c.key}` }, c.key), ` (${c.category}) — ${c.relation_kinds.map((k) => (k === 'embedding'
        ? `embedding (z cosine ${fmt(c.similarity ?? 0, 2)})` : k.replace('_', ' '))).join(', ')}`
      + `${c.admin_link ? ', admin link' : ''}; attention ${fmt(100 * c.attention, 1)} %`
      + `${c.in_training_graph ? '' : ' (added after training)'}`)));
    const retrieved = el('ol', { id: 'try-retrieved', class: 'explanation' }, (a.retrieved || []).map((o) => el('li', {},
      el('a', { href: `#/object/${o.key}` }, o.key), ` (${o.category}) — ${fmt(100 * o.weight, 0)} % of the votes; `
      + `fit ${fmt(o.fit_distance, 3)} (chamfer, object radius 1)`)));
    const voted = (a.retrieved || []).length ? [
      el('p', {}, `Method ${a.method}: its codes were voted by these known objects, each aligned to it:`), retrieved,
      el('p', {}, `The graph's attention (GAT, self attention ${fmt(100 * a.self_attention, 1)} %):`)]
      : [el('p', {}, `It came from these known objects and relations (self attention ${fmt(100 * a.self_attention, 1)}`
        + ' %):')];
    clear($('#try-explain-box', root)).append(
      el('p', {}, el('strong', {}, `Grasp type: ${a.grasp_type}. `)), ...voted,
      explanation, ...(a.fallback ? [el('p', { id: 'try-fallback', class: 'muted' }, `Fallback: ${a.fallback.detail}`)]
        : []), parts, groups,
      el('p', { class: 'muted' }, `model ${Object.entries(a.model || {}).map(([k, v]) => `${k} ${String(v).slice(0,
        12)}`).join(', ')}; graph version ${a.graph?.worker_kg_version ?? a.graph?.kg_version ?? '?'}`));
    result.dataset.state = 'ready';
  }

  async grasp() {
    const root = this.root;
    const k = Number($('#try-k', root).value) || 1;
    const answer = await withProgress({ progress: this.graspProgress, problem: $('#try-grasp-problem', root),
      button: $('#try-grasp', root), label: `Synthesising ${k} grasp${k === 1 ? '' : 's'}` },
    () => postForm('/v1/grasps', this._form({ k })));
    if (answer) await showCandidates($('#try-candidates', root), answer, 'try');
  }
}
