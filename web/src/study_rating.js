// The human-likeness rating page in GENEA 2022/2023's HEMVIP layout (docs/study.md): one page per
// clip with every system's motion of it as a numbered stimulus, one player (the clip's audio with
// the stimulus being played), a 0-100 slider per stimulus that unlocks once the stimulus has
// played to the end, pages and stimuli in a random order per participant, attention checks (a
// stimulus that asks, from attention_at of the clip on, for a slider value), and at the end a CSV
// in the format `llanim study --responses` reads: participant,page,clip,system,rating,check.
import { Stage } from './player.js';
import { loadClip } from './clips.js';
import { h } from './dom.js';
import { rngFrom, shuffle, csvField, introScreen } from './study_common.js';

export const RATING_HEADER = 'participant,page,clip,system,rating,check';
export const CHECK_SYSTEM = 'attention-check';

// Pages for one participant: clips in random order, each with every system in random order;
// `attention_checks` distinct pages get one more stimulus (a random system's motion) that asks
// for a value in 5-95.
export function buildPages(data, participant) {
  const rng = rngFrom(participant);
  const pages = data.clips.map((clip) => ({
    clip,
    stimuli: shuffle(data.systems.map((system) => ({ system, check: null })), rng),
  }));
  shuffle(pages, rng);
  const chosen = shuffle(pages.map((_, i) => i), rng).slice(0, Math.min(data.attention_checks, pages.length));
  for (const i of chosen) {
    const system = data.systems[Math.floor(rng() * data.systems.length)];
    const asked = 5 + Math.floor(rng() * 91);
    const at = Math.floor(rng() * (pages[i].stimuli.length + 1));
    pages[i].stimuli.splice(at, 0, { system, check: asked });
  }
  return pages;
}

// A vertical 0-100 slider and the value it is set to ('–' until the participant moves it).
function slider(onInput) {
  const input = h('input', { type: 'range', min: 0, max: 100, step: 1, value: 50, disabled: true, className: 'rating' });
  Object.assign(input.style, { writingMode: 'vertical-lr', direction: 'rtl', height: '220px', width: '28px' });
  const value = h('div', { className: 'rating-value', textContent: '–' });
  Object.assign(value.style, { textAlign: 'center', fontVariantNumeric: 'tabular-nums', minHeight: '1.4em' });
  input.oninput = () => {
    value.textContent = input.value;
    onInput(Number(input.value));
  };
  return { input, value };
}

// HEMVIP's five labelled bands beside the sliders, top (80-100) to bottom (0-20).
function bands(labels) {
  const col = h('div', { className: 'rating-labels' });
  Object.assign(col.style, { display: 'flex', flexDirection: 'column', justifyContent: 'space-around', height: '220px',
                             marginTop: '1.75em', color: '#666', textAlign: 'right' });
  for (const l of labels) col.append(h('div', { textContent: l }));
  return col;
}

export function initRatingStudy(data) {
  const app = document.getElementById('app');
  const st = { screen: 'intro', index: 0, pages: [], rows: [], participant: '', csv: null, stage: null,
               page: null, checksPassed: 0, checks: 0 };
  window.llanimStudy = {
    state: () => ({
      design: 'rating',
      screen: st.screen,
      page: st.index,
      total: st.pages.length,
      stimuli: st.page ? st.page.map((s) => ({ played: s.played, rated: s.rated, value: s.value, check: s.check,
                                                 system: s.system })) : [],
      passed: st.checksPassed,
      checks: st.checks,
      stage: st.stage ? st.stage.state() : null,
    }),
  };

  const intro = () =>
    introScreen(app, data, `${data.clips.length} page(s) of ${data.systems.length} videos to rate.`, (participant) => {
      st.participant = participant;
      st.pages = buildPages(data, participant);
      st.index = 0;
      page();
    });

  const page = async () => {
    st.screen = 'page';
    app.textContent = '';
    const p = st.pages[st.index];
    const progress = h('p', { className: 'progress', textContent: `Page ${st.index + 1} of ${st.pages.length}` });
    const question = h('p', { className: 'question', textContent: data.question });
    const holder = h('div', { className: 'rating-player' });
    holder.style.position = 'relative';
    const banner = h('p', { className: 'attention', hidden: true });
    Object.assign(banner.style, { position: 'absolute', left: '12px', top: '40px', margin: 0, padding: '6px 10px',
                                  background: 'rgba(255,255,255,0.9)', maxWidth: '280px' });
    holder.append(banner);
    const next = h('button', { id: 'next', textContent: st.index + 1 < st.pages.length ? 'Next page' : 'Finish',
                               disabled: true });
    const hint = h('p', { className: 'hint' });
    const row = h('div', { className: 'rating-row' });
    Object.assign(row.style, { display: 'flex', gap: '14px', alignItems: 'flex-start', margin: '10px 0' });
    row.append(bands(data.labels));
    const state = p.stimuli.map((s) => ({ ...s, played: !data.require_full_playback, rated: false, value: null }));
    st.page = state;
    const update = () => {
      const ready = state.every((s) => s.played && s.rated);
      next.disabled = !ready;
      const left = state.filter((s) => !s.played).length, unrated = state.filter((s) => !s.rated).length;
      hint.textContent = ready ? '' : left ? `Play every video to the end (${left} left), then rate it.`
                                           : `Rate every video (${unrated} left).`;
    };
    const controls = state.map((s, k) => {
      const play = h('button', { className: 'play-stimulus', textContent: `Play ${k + 1}` });
      const sl = slider((v) => {
        s.value = v;
        s.rated = true;
        update();
      });
      sl.input.disabled = !s.played;
      const col = h('div', { className: 'stimulus' }, play, sl.input, sl.value);
      Object.assign(col.style, { display: 'flex', flexDirection: 'column', alignItems: 'center', gap: '4px' });
      row.append(col);
      return { play, input: sl.input, col };
    });
    app.append(progress, question, holder, row, hint, next);
    update();
    const payload = await loadClip(p.clip.name, p.clip.script);

    // One player, as HEMVIP: pressing a stimulus's button plays it from the start in the view.
    const show = (k) => {
      if (st.stage) st.stage.dispose();
      banner.hidden = true;
      const s = state[k];
      for (const [j, c] of controls.entries()) c.col.style.outline = j === k ? '2px solid #2060c0' : 'none';
      const stage = new Stage(holder, {
        systems: [{ label: `Video ${k + 1}`, bvh: payload.bvh[s.system] }],
        audioSrc: data.audio ? p.clip.audio : null, words: null, showControls: false,
        onEnded: () => {
          s.played = true;
          controls[k].input.disabled = false;
          update();
        },
      });
      st.stage = stage;
      if (s.check !== null) {
        banner.textContent = `Attention! Please set the slider of this video to ${s.check}.`;
        const watch = () => {
          if (st.stage !== stage || !stage.el.isConnected) return;
          if (stage.clock.time >= data.attention_at * stage.duration) banner.hidden = false;
          else requestAnimationFrame(watch);
        };
        requestAnimationFrame(watch);
      }
      stage.play();
    };
    controls.forEach((c, k) => (c.play.onclick = () => show(k)));

    next.onclick = () => {
      for (const s of state) {
        const rating = String(s.value);
        if (s.check !== null) {
          st.checks++;
          if (Math.abs(s.value - s.check) <= data.tolerance) st.checksPassed++;
          st.rows.push([st.participant, String(st.index + 1), p.clip.name, CHECK_SYSTEM, rating, String(s.check)]);
        } else {
          st.rows.push([st.participant, String(st.index + 1), p.clip.name, s.system, rating, '']);
        }
      }
      if (st.stage) st.stage.dispose();
      st.stage = null;
      st.page = null;
      st.index++;
      if (st.index < st.pages.length) page();
      else done();
    };
  };

  const done = () => {
    st.screen = 'done';
    app.textContent = '';
    st.csv = [RATING_HEADER, ...st.rows.map((r) => r.map(csvField).join(','))].join('\n') + '\n';
    const ok = st.checksPassed === st.checks;
    const name = `ratings_${st.participant}${ok ? '' : '_failed-attention'}.csv`;
    const link = h('a', { id: 'download', textContent: 'Download the ratings (CSV)', download: name,
                          href: URL.createObjectURL(new Blob([st.csv], { type: 'text/csv' })) });
    const rated = st.rows.filter((r) => r[5] === '').length;
    app.append(h('h1', { textContent: 'Thank you' }),
               h('p', { textContent: `${rated} ratings; attention checks passed: ${st.checksPassed} of ${st.checks}.` }),
               ok ? '' : h('p', { className: 'error', textContent: 'Some attention checks were missed: the file name says so, and `llanim study` leaves such participants out.' }),
               h('p', {}, link));
  };

  intro();
}
