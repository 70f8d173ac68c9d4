// The pairwise user-study page (the paper's protocol): for every clip and pair of systems, the two
// motions side by side on the same audio, sides and order randomised per participant, one
// question with five answers, attention checks at random places, and at the end a CSV of the
// answers in the format `llanim study --responses` reads (participant,clip,left,right,response).
// A page written with `--design rating` (data.design) is GENEA's rating study instead
// (study_rating.js).
import { Stage } from './player.js';
import { loadClip } from './clips.js';
import { h } from './dom.js';
import { initRatingStudy } from './study_rating.js';
import { rngFrom, shuffle, csvField, introScreen } from './study_common.js';


export function buildTrials(data, participant) {
  const rng = rngFrom(participant);
  const trials = [];
  for (const clip of data.clips)
    for (let i = 0; i < data.systems.length; i++)
      for (let j = i + 1; j < data.systems.length; j++) {
        const swap = rng() < 0.5;
        trials.push({ clip, left: data.systems[swap ? j : i], right: data.systems[swap ? i : j], attention: null });
      }
  shuffle(trials, rng);
  for (let k = 0; k < data.attention_checks && trials.length; k++) {
    const base = trials[Math.floor(rng() * trials.length)];
    const check = { ...base, attention: Math.floor(rng() * data.answers.length) };
    trials.splice(Math.floor(rng() * (trials.length + 1)), 0, check);
  }
  return trials;
}

export function initStudy(data) {
  if (data.design === 'rating') return initRatingStudy(data);
  const app = document.getElementById('app');
  const st = { screen: 'intro', index: 0, trials: [], answers: [], attention: [], participant: '', csv: null, stage: null };
  window.llanimStudy = {
    state: () => ({
      screen: st.screen,
      trial: st.index,
      total: st.trials.length,
      attention_trial: st.trials[st.index] ? st.trials[st.index].attention !== null : false,
      passed: st.attention.filter((a) => a).length,
      checks: st.attention.length,
      stage: st.stage ? st.stage.state() : null,
    }),
  };

  const intro = () =>
    introScreen(app, data, `${data.clips.length} clip(s), ${data.systems.length} systems: ${
      data.clips.length * (data.systems.length * (data.systems.length - 1)) / 2 + data.attention_checks} pairs to judge.`,
    (participant) => {
      st.participant = participant;
      st.trials = buildTrials(data, participant);
      st.index = 0;
      trial();
    });

  const trial = async () => {
    st.screen = 'trial';
    app.textContent = '';
    const t = st.trials[st.index];
    const progress = h('p', { className: 'progress', textContent: `Pair ${st.index + 1} of ${st.trials.length}` });
    const holder = h('div');
    const banner = h('p', { className: 'attention', hidden: true,
                            textContent: t.attention === null ? '' : `Attention check: please answer “${data.answers[t.attention]}”.` });
    const question = h('p', { className: 'question', textContent: data.question });
    const next = h('button', { id: 'next', textContent: st.index + 1 < st.trials.length ? 'Next' : 'Finish', disabled: true });
    let played = !data.require_full_playback;
    let choice = null;
    const options = data.answers.map((label, k) => {
      const input = h('input', { type: 'radio', name: 'answer', value: String(k), disabled: !played });
      input.onchange = () => {
        choice = k;
        next.disabled = false;
      };
      return h('label', { className: 'answer' }, input, ' ' + label);
    });
    const hint = h('p', { className: 'hint', textContent: played ? '' : 'Watch the pair to the end to answer.' });
    app.append(progress, holder, banner, question, h('div', { className: 'answers' }, ...options), hint, next);
    const payload = await loadClip(t.clip.name, t.clip.script);
    st.stage = new Stage(holder, {
      systems: [{ label: 'Left', bvh: payload.bvh[t.left] }, { label: 'Right', bvh: payload.bvh[t.right] }],
      audioSrc: t.clip.audio, words: null, showControls: false,
      onEnded: () => {
        played = true;
        hint.textContent = '';
        for (const o of options) o.querySelector('input').disabled = false;
      },
    });
    if (t.attention !== null) {
      const watch = () => {
        if (!banner.isConnected) return;
        if (st.stage.clock.time >= data.attention_at * st.stage.duration) banner.hidden = false;
        else requestAnimationFrame(watch);
      };
      requestAnimationFrame(watch);
    }
    next.onclick = () => {
      if (t.attention !== null) st.attention.push(choice === t.attention);
      else st.answers.push({ clip: t.clip.name, left: t.left, right: t.right, response: data.codes[choice] });
      st.stage.dispose();
      st.stage = null;
      st.index++;
      if (st.index < st.trials.length) trial();
      else done();
    };
  };

  const done = () => {
    st.screen = 'done';
    app.textContent = '';
    const lines = ['participant,clip,left,right,response'];
    for (const a of st.answers) lines.push([st.participant, a.clip, a.left, a.right, a.response].map(csvField).join(','));
    st.csv = lines.join('\n') + '\n';
    const passed = st.attention.filter((a) => a).length;
    const ok = passed === st.attention.length;
    const name = `responses_${st.participant}${ok ? '' : '_failed-attention'}.csv`;
    const link = h('a', { id: 'download', textContent: 'Download the answers (CSV)', download: name,
                          href: URL.createObjectURL(new Blob([st.csv], { type: 'text/csv' })) });
    app.append(h('h1', { textContent: 'Thank you' }),
               h('p', { textContent: `${st.answers.length} answers; attention checks passed: ${passed} of ${st.attention.length}.` }),
               ok ? '' : h('p', { className: 'error', textContent: 'Some attention checks were missed: the file name says so, and such answers are usually left out of the analysis.' }),
               h('p', {}, link));
  };

  intro();
}
