// The ranked grasp candidates of one answer (POST /v1/grasps): a rank picker, the candidate's GLB scene (object
// coloured by touch code, the hand's links) from /v1/grasps/{id}/scene.glb?rank=R, what the record says about it,
// and its joint angles and palm pose as JSON to copy.

import { codeColours } from './api.js';
import { el, clear, fmt, showProblem, hideProblem, swatch } from './dom.js';
import { Viewer } from './viewer.js';

/** The part of a candidate a controller needs: joint angles by name (rad) and the palm pose (object frame, m). */
export function controllerJSON(g) {
  const joints = Object.fromEntries(g.joint_names.map((n, i) => [n, g.joint_positions[i]]));
  const real = Object.fromEntries(g.real_joint_names.map((n, i) => [n, g.joint_positions[i]]));
  const pose = ({ position, quaternion_wxyz, matrix, link, frame, units }) => ({
    link, frame, units, position, quaternion_wxyz, matrix });
  return {
    grasp_type: g.grasp_type, rank: g.rank, success: g.success,
    joint_positions_rad: joints, real_joint_positions_rad: real,
    palm_pose: pose(g.palm_pose), approach_pose: { ...pose(g.approach_pose), offset_m: g.approach_pose.offset_m },
  };
}

async function copyText(text, button) {
  const old = button.textContent;
  try {
    await navigator.clipboard.writeText(text);
    button.textContent = 'Copied';
  } catch {
    button.textContent = 'Select the text and copy it';
  }
  setTimeout(() => { button.textContent = old; }, 2000);
}

/** Show an answer in ``box``; ``idPrefix`` keeps element ids unique per view. */
export function showCandidates(box, answer, idPrefix) {
  clear(box);
  const grasps = answer.grasps || [];
  const subject = answer.object || {};
  const heading = el('h4', {}, `${grasps.length} candidate${grasps.length === 1 ? '' : 's'} for `
    + `${subject.name || subject.object} (${subject.grasp_type} grasp)`);
  const picker = el('div', { class: 'rank-picker', role: 'radiogroup', 'aria-label': 'candidate rank' });
  const viewerBox = el('div', { class: 'viewer scene-viewer', id: `${idPrefix}-scene` });
  const caption = el('figcaption', {});
  const problem = el('div', { class: 'problem', role: 'alert', hidden: true });
  const facts = el('dl', { class: 'facts' });
  const jsonPre = el('pre', { class: 'json', id: `${idPrefix}-json`, tabindex: '0',
    'aria-label': 'joint angles and palm pose as JSON' });
  const copy = el('button', { type: 'button', onclick: () => copyText(jsonPre.textContent, copy) },
    'Copy joint angles and palm pose (JSON)');
  const full = el('pre', { class: 'json small' });
  box.append(heading, picker,
    el('div', { class: 'candidate-layout' },
      el('figure', { class: 'viewer-figure' }, viewerBox, caption),
      el('div', {}, problem, facts, copy, jsonPre,
        el('details', {}, el('summary', {}, 'The full candidate record'), full))));
  box.dataset.answer = answer.id;
  const legendBox = el('div', { class: 'scene-legend' });
  box.querySelector('.viewer-figure').append(legendBox);
  const names = subject.part_names || [];
  const codes = subject.touch_codes || [];
  if (names.length === codes.length && names.length) {
    codeColours(codes).then((colours) => {
      legendBox.append(el('p', {}, 'Scene legend: ', ...names.map((n, i) => el('span', { class: 'legend-item' },
        swatch(colours[codes[i]].hex, `colour of ${colours[codes[i]].touch_code_text}`), ' ',
        `${n.replace(/^code_[0-9a-f]{4}$/, 'predicted part')} `, el('code', {}, colours[codes[i]].touch_code_text),
        ` (${colours[codes[i]].words})`))));
    }).catch(() => {});
  }
  const viewer = new Viewer(viewerBox, 'grasp scene');

  const select = async (rank) => {
    picker.querySelectorAll('[role=radio]').forEach((b) => {
      b.setAttribute('aria-checked', String(Number(b.dataset.rank) === rank));
      b.tabIndex = Number(b.dataset.rank) === rank ? 0 : -1;
    });
    const g = grasps[rank];
    const outcome = g.success ? 'success' : `not a success: ${g.reason}`;
    const touching = g.link_distances.filter((d) => d.required).map((d) => `${d.hand_part} `
      + `${d.touching ? 'touching' : `${fmt(1000 * d.distance_m, 0)} mm from`} ${d.parts.join('/')}`);
    const text = `Grasp candidate ${rank} of ${subject.name || subject.object}: the Shadow hand in a ${g.grasp_type} `
      + `grasp (${outcome}). Object parts coloured by touch code; each hand link a code asks for in that code's `
      + `colour, the others grey. Palm at ${g.palm_pose.position.map((v) => fmt(v)).join(', ')} m. `
      + `Required links: ${touching.join('; ') || 'none'}.`;
    viewer.setLabel(text);
    caption.textContent = text.slice(0, text.indexOf(' Required links:'));
    clear(facts).append(
      el('dt', {}, 'outcome'), el('dd', {}, outcome),
      el('dt', {}, 'touch satisfaction'), el('dd', {}, `${fmt(100 * g.touch_satisfaction, 0)} %`),
      el('dt', {}, 'required links'), el('dd', {}, el('details', {}, el('summary', {}, `${g.link_distances.filter(
        (d) => d.required && d.touching).length} of ${touching.length} touching their parts`),
      el('ul', {}, touching.map((t) => el('li', {}, t))))),
      el('dt', {}, 'penetration'), el('dd', {}, `${fmt(1000 * g.penetration_m, 1)} mm`),
      el('dt', {}, 'energy'), el('dd', {}, fmt(g.energy.total, 4)),
      el('dt', {}, 'start rotation'), el('dd', {}, `${g.rotation_candidate.description} `
        + `(${g.rotation_candidate.source})`),
      el('dt', {}, 'palm position (m)'), el('dd', {}, g.palm_pose.position.map((v) => fmt(v)).join(', ')),
      el('dt', {}, 'palm quaternion (w, x, y, z)'), el('dd', {}, g.palm_pose.quaternion_wxyz.map((v) => fmt(v))
        .join(', ')));
    jsonPre.textContent = JSON.stringify(controllerJSON(g), null, 2);
    full.textContent = JSON.stringify(g, null, 2);
    hideProblem(problem);
    viewerBox.dataset.rank = String(rank);
    try {
      await viewer.showGLB(`/v1/grasps/${answer.id}/scene.glb?rank=${rank}`);
    } catch (err) {
      // the loader's error has no problem document: fetch the scene once more to show its title and detail
      try {
        const r = await fetch(`/v1/grasps/${answer.id}/scene.glb?rank=${rank}`);
        const body = await r.json();
        showProblem(problem, { title: body.title, detail: body.detail, status: r.status });
      } catch {
        showProblem(problem, { title: 'Scene not loaded', detail: String(err.message || err) });
      }
    }
  };

  grasps.forEach((g, rank) => {
    const button = el('button', { type: 'button', role: 'radio', dataset: { rank: String(rank) },
      onclick: () => select(rank) }, `#${rank} ${g.success ? '✓ success' : '✗ failed'}`);
    button.addEventListener('keydown', (ev) => {
      const step = { ArrowRight: 1, ArrowDown: 1, ArrowLeft: -1, ArrowUp: -1 }[ev.key];
      if (!step) return;
      ev.preventDefault();
      const next = (rank + step + grasps.length) % grasps.length;
      picker.querySelector(`[data-rank="${next}"]`).focus();
      select(next);
    });
    picker.append(button);
  });
  if (grasps.length) return select(0);
  return Promise.resolve();
}
