// The ranked grasp candidates of one answer (POST /v1/grasps): a rank picker, the candidate's GLB scene (object
// coloured by touch code, the hand's links) from /v1/grasps/{id}/scene.glb?rank=R with its execution stages
// (pre-grasp -> grasp -> squeeze, a play control), what the record says about it (the physics check's verdict and
// any fallback included), and its joint angles, execution targets and palm pose as JSON to copy.

import { codeColours } from './api.js';
import { el, clear, fmt, showProblem, hideProblem, swatch } from './dom.js';
import { Viewer } from './viewer.js';

/** The execution stages, in the order a robot executes them, with their names on the page. */
export const STAGES = [['pregrasp', 'pre-grasp'], ['grasp', 'grasp'], ['squeeze', 'squeeze']];
/** How long the play control shows each stage (ms). */
const STAGE_MS = 900;

/** The part of a candidate a controller needs: joint angles by name (rad), the execution stages' joint and
 * actuator targets by name, and the palm pose (object frame, m). */
export function controllerJSON(g) {
  const byName = (names, values) => Object.fromEntries(names.map((n, i) => [n, values[i]]));
  const joints = byName(g.joint_names, g.joint_positions);
  const real = byName(g.real_joint_names, g.joint_positions);
  const pose = ({ position, quaternion_wxyz, matrix, link, frame, units }) => ({
    link, frame, units, position, quaternion_wxyz, matrix });
  const out = {
    grasp_type: g.grasp_type, rank: g.rank, success: g.success,
    joint_positions_rad: joints, real_joint_positions_rad: real,
    palm_pose: pose(g.palm_pose), approach_pose: { ...pose(g.approach_pose), offset_m: g.approach_pose.offset_m },
  };
  if (g.execution) {
    out.execution = Object.fromEntries(STAGES.map(([s]) => [s, {
      joint_positions_rad: byName(g.joint_names, g.execution[s].joint_positions),
      actuator_targets: byName(g.actuator_names, g.execution[s].actuator_targets),
    }]));
    out.execution.squeeze_rad = g.execution.squeeze_rad;
  }
  return out;
}

/** The physics check's verdict in words. */
export function verdictText(v) {
  if (!v) return 'not verified (no physics check was asked for)';
  const axes = v.axes_held.length ? `held on ${v.axes_held.join(', ')}` : 'held on no axis';
  return `${v.held ? 'held' : 'did not hold'}: ${axes} of ${v.axes_tried.join(', ')} tried in ${v.simulator}; `
    + `worst drift ${fmt(1000 * v.drift_m, 1)} mm, turn ${fmt(v.rotation_deg, 1)}°; `
    + `${fmt(v.seconds, 2)} s${v.cached ? ' (cached verdict)' : ''}`;
}

/** How far past contact the squeeze goes, in words (one amount or per finger). */
function squeezeText(ex) {
  const amounts = Object.entries(ex.squeeze_rad || {});
  const same = amounts.every(([, v]) => v === amounts[0][1]);
  const rad = (v) => `${fmt(v, 2)} rad`;
  return same && amounts.length ? `closing joints ${rad(amounts[0][1])} past contact`
    : amounts.map(([f, v]) => `${f} ${rad(v)}`).join(', ') + ' past contact';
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
    'aria-label': 'joint angles, execution targets and palm pose as JSON' });
  const copy = el('button', { type: 'button', onclick: () => copyText(jsonPre.textContent, copy) },
    'Copy joint angles, execution targets and palm pose (JSON)');
  const full = el('pre', { class: 'json small' });
  const stageButtons = STAGES.map(([stage, name]) => el('button', { type: 'button', role: 'radio',
    dataset: { stage }, 'aria-checked': String(stage === 'grasp'), onclick: () => showStage(stage, true) }, name));
  const play = el('button', { type: 'button', class: 'stage-play', id: `${idPrefix}-play`,
    'aria-label': 'play the execution: pre-grasp, grasp, squeeze', onclick: () => playStages() },
  '▶ play pre-grasp → grasp → squeeze');
  const stageText = el('p', { class: 'stage-text', 'aria-live': 'polite' });
  const stageBar = el('div', { class: 'stage-control', id: `${idPrefix}-stages` },
    el('div', { class: 'rank-picker', role: 'radiogroup', 'aria-label': 'execution stage' }, stageButtons), play,
    stageText);
  box.append(heading, picker,
    el('div', { class: 'candidate-layout' },
      el('figure', { class: 'viewer-figure' }, viewerBox, stageBar, caption),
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
  let current = null; // the shown candidate
  let timer = null;

  const stageWords = (g, stage) => {
    const ex = g.execution;
    if (!ex) return 'this record has no execution targets';
    return {
      pregrasp: 'pre-grasp: the palm at the grasp pose, the closing joints opened (where a robot starts)',
      grasp: 'grasp: the contact posture',
      squeeze: `squeeze: ${squeezeText(ex)} (what a position-controlled hand is sent to, to press)`,
    }[stage];
  };

  function showStage(stage, stop = false) {
    if (stop && timer) { clearInterval(timer); timer = null; play.disabled = false; }
    stageButtons.forEach((b) => b.setAttribute('aria-checked', String(b.dataset.stage === stage)));
    const nodes = viewer.showStage(stage);
    viewerBox.dataset.stage = stage;
    if (current) {
      stageText.textContent = stageWords(current, stage) + (nodes || stage === 'grasp' ? ''
        : ' (the 3D scene carries the grasp posture only)');
    }
  }

  function playStages() {
    if (timer) clearInterval(timer);
    let k = 0;
    play.disabled = true;
    showStage(STAGES[0][0]);
    timer = setInterval(() => {
      k += 1;
      if (k >= STAGES.length) {
        clearInterval(timer);
        timer = null;
        play.disabled = false;
        return;
      }
      showStage(STAGES[k][0]);
    }, STAGE_MS);
  }

  const select = async (rank) => {
    picker.querySelectorAll('[role=radio]').forEach((b) => {
      b.setAttribute('aria-checked', String(Number(b.dataset.rank) === rank));
      b.tabIndex = Number(b.dataset.rank) === rank ? 0 : -1;
    });
    const g = grasps[rank];
    current = g;
    const outcome = g.success ? 'success' : `not a success: ${g.reason}`;
    const touching = g.link_distances.filter((d) => d.required).map((d) => `${d.hand_part} `
      + `${d.touching ? 'touching' : `${fmt(1000 * d.distance_m, 0)} mm from`} ${d.parts.join('/')}`);
    const check = g.verified ? ` Physics check: ${g.verified.held ? 'held' : 'did not hold'}.` : '';
    const text = `Grasp candidate ${rank} of ${subject.name || subject.object}: the Shadow hand in a ${g.grasp_type} `
      + `grasp (${outcome}).${check} Object parts coloured by touch code; each hand link a code asks for in that code's `
      + `colour, the others grey. Palm at ${g.palm_pose.position.map((v) => fmt(v)).join(', ')} m. `
      + `Required links: ${touching.join('; ') || 'none'}.`;
    viewer.setLabel(text);
    caption.textContent = text.slice(0, text.indexOf(' Required links:'));
    clear(facts).append(
      el('dt', {}, 'outcome'), el('dd', {}, outcome),
      el('dt', {}, 'physics check'), el('dd', { class: 'verdict' }, verdictText(g.verified)),
      ...(g.fallback ? [el('dt', {}, 'fallback'), el('dd', { class: 'fallback' },
        `${g.fallback.level === 'grasp' ? 'grasped without the touch codes' : 'touch codes from a fallback'}: `
        + `${g.fallback.method} (${g.fallback.detail})`)] : []),
      ...(g.execution ? [el('dt', {}, 'execution'), el('dd', {}, `pre-grasp → grasp → squeeze; `
        + squeezeText(g.execution))] : []),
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
      showStage('grasp', true);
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
    const held = g.verified ? (g.verified.held ? ', held in simulation' : ', dropped in simulation') : '';
    const button = el('button', { type: 'button', role: 'radio', dataset: { rank: String(rank) },
      onclick: () => select(rank) }, `#${rank} ${g.success ? '✓ success' : '✗ failed'}${held}`);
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
