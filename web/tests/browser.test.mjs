// Browser tests of the report and study pages in Debian's chromium, headless, driven by
// playwright-core. Builds a tiny sweep with the llanim binary (synthetic corpus, two audio runs),
// writes the report and the study page, then: the report plays (every skeleton has the BVH's
// joint count, frames advance, the screenshot is not blank, each view draws the shaded body of
// web/src/body_style.json on its floor with a shadow and the picture moves with the clip,
// scrubbing moves the clock, curves and tables are there); the study page is clicked through as a participant (attention checks
// answered as asked) and the downloaded CSV is analysed by `llanim study`.
//
//   node web/tests/browser.test.mjs build/llanim
// Environment: LLANIM_CHROMIUM (default /usr/bin/chromium), LLANIM_BROWSER_OUT (keeps the
// fixtures and screenshots there instead of a temporary directory).
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import assert from 'node:assert/strict';

const llanim = path.resolve(process.argv[2] || 'build/llanim');
const browserPath = process.env.LLANIM_CHROMIUM || '/usr/bin/chromium';
// Exit status 77 is CTest's "skipped" (SKIP_RETURN_CODE).
if (!fs.existsSync(browserPath)) {
  console.log(`browser tests: SKIPPED (${browserPath} not found; scripts/setup.sh installs Debian's chromium)`);
  process.exit(77);
}
let chromium;
try {
  ({ chromium } = await import('playwright-core'));
} catch (e) {
  console.log(`browser tests: SKIPPED (playwright-core not installed: run scripts/setup.sh, which runs npm ci in web/)`);
  process.exit(77);
}
const work = process.env.LLANIM_BROWSER_OUT ? path.resolve(process.env.LLANIM_BROWSER_OUT)
                                            : fs.mkdtempSync(path.join(os.tmpdir(), 'llanim-browser-'));
fs.rmSync(work, { recursive: true, force: true });
fs.mkdirSync(work, { recursive: true });
let checks = 0;
const check = (cond, what) => {
  assert.ok(cond, what);
  checks++;
};
const run = (...args) => execFileSync(llanim, ['--threads', '1', ...args], { cwd: work, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });

// Fixtures: corpus, caches, a two-run sweep (tiny model), the report and the study page.
const tiny = ['model.d_model=32', 'model.n_head=2', 'model.d_head=16', 'model.d_inner=64', 'model.n_self_layers=1',
              'model.n_cross_layers=1', 'model.seg_len=15', 'model.mem_len=30', 'model.n_speakers=4', 'model.audio_dim=0',
              'model.text_dim=0', 'train.batch=4', 'train.epochs=1', 'train.lr=1e-3', 'sweep.variants=[audio]',
              'sweep.seeds=[1,2]', 'train.cache=cache', 'data.root=corpus'].flatMap((s) => ['--set', s]);
run('synth', '--out', 'corpus', '--set', 'synth.clips=4', '--set', 'synth.seconds=6', '--set', 'synth.speakers=2');
run('prepare', '--data', 'corpus', '--out', 'cache');
run('embed-audio', '--data', 'corpus', '--out', 'cache');
run('sweep', '--out', 'sweep', ...tiny);
run('report', '--runs', 'sweep', '--out', 'report');
run('study-page', '--runs', 'sweep', '--clips', 'val_2023_v0_000,val_2023_v0_001', '--out', 'study',
    '--set', 'study_page.require_full_playback=false', '--set', 'study_page.attention_at=0.2');

const gtBvh = fs.readFileSync(path.join(work, 'corpus/val/main-agent/bvh/val_2023_v0_000_main-agent.bvh'), 'utf8');
const expectedJoints = (gtBvh.match(/^\s*(ROOT|JOINT|End Site)\b/gm) || []).length;

// The shaded body's colours as the canvas shows them (sRGB bytes of the json's linear RGB).
const style = JSON.parse(fs.readFileSync(new URL('../src/body_style.json', import.meta.url), 'utf8'));
const srgb = (x) => Math.round(255 * (x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055));
const shown = (rgb) => rgb.map(srgb);

// Pixel classes of a PNG (decoded in the page): the body's blue (lit or in its own shade), the
// floor's two tile shades, the shadow (the floor darkened to color.shadow of its linear shade),
// the hands and head. Also the pixels themselves, to compare two pictures.
async function pixelClasses(page, png) {
  return page.evaluate(async ({ b64, floorLight, floorDark, shadowLight }) => {
    const img = new Image();
    img.src = 'data:image/png;base64,' + b64;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    const near = (i, rgb, tol) => Math.abs(d[i] - rgb[0]) <= tol && Math.abs(d[i + 1] - rgb[1]) <= tol && Math.abs(d[i + 2] - rgb[2]) <= tol;
    const n = { body: 0, floor: 0, shadow: 0, skin: 0, pixels: d.length / 4 };
    for (let i = 0; i < d.length; i += 4) {
      const [r, gg, b] = [d[i], d[i + 1], d[i + 2]];
      if (b > r + 30 && b > gg + 10) n.body++;
      else if (near(i, floorLight, 4) || near(i, floorDark, 4)) n.floor++;
      else if (Math.abs(r - gg) <= 3 && Math.abs(gg - b) <= 4 && r <= shadowLight + 4 && r >= shadowLight - 24) n.shadow++;
      else if (r > b + 25 && r > gg) n.skin++;
    }
    return { ...n, rgb: Array.from(d.filter((_, i) => i % 4 !== 3)) };
  }, { b64: png.toString('base64'), floorLight: shown(style.color.floor_light), floorDark: shown(style.color.floor_dark),
       shadowLight: srgb(style.color.shadow * style.color.floor_light[0]) });
}

const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'llanim-chromium-profile-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: browserPath,
  headless: true,
  acceptDownloads: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-dev-shm-usage',
         '--autoplay-policy=no-user-gesture-required'],
  viewport: { width: 1280, height: 1000 },
});
const errors = [];
try {
  // ---- the report ----
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(`report: ${e.message}`));
  page.on('console', (m) => m.type() === 'error' && errors.push(`report console: ${m.text()}`));
  // The site must not reach the network: every request is a file.
  page.on('request', (r) => check(r.url().startsWith('file://') || r.url().startsWith('blob:') || r.url().startsWith('data:'),
                                  `network request from the report: ${r.url()}`));
  await page.goto('file://' + path.join(work, 'report/index.html'));
  await page.waitForFunction(() => window.llanimReport && (window.llanimReport.ready || window.llanimReport.error), null, { timeout: 30000 });
  check(!(await page.evaluate(() => window.llanimReport.error)), 'the report loaded its first clip');
  let s = await page.evaluate(() => window.llanimReport.state());
  check(s.views.length === 3, `three skeletons (ground truth + 2 runs), got ${s.views.length}`);
  for (const v of s.views) check(v.joints === expectedJoints, `${v.label}: ${v.joints} joints, the BVH has ${expectedJoints}`);
  check(s.views[0].label === 'ground-truth', 'ground truth first');
  await page.click('button.play');
  await page.waitForTimeout(1200);
  const s1 = await page.evaluate(() => window.llanimReport.state());
  await page.waitForTimeout(600);
  const s2 = await page.evaluate(() => window.llanimReport.state());
  check(s1.playing && s2.playing, 'playing after Play');
  for (let k = 0; k < s2.views.length; k++) {
    check(s1.views[k].frame > 0, `${s1.views[k].label}: frame ${s1.views[k].frame} after 1.2 s of playback`);
    check(s2.views[k].frame > s1.views[k].frame, `${s2.views[k].label}: frames advance (${s1.views[k].frame} -> ${s2.views[k].frame})`);
  }
  const shot = await page.screenshot({ path: path.join(work, 'report.png'), fullPage: false });
  // Not blank: many distinct colours where the skeletons are drawn.
  const stats = await page.evaluate(async (b64) => {
    const img = new Image();
    img.src = 'data:image/png;base64,' + b64;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    const colours = new Set();
    let dark = 0;
    for (let i = 0; i < d.length; i += 4) {
      colours.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
      if (d[i] + d[i + 1] + d[i + 2] < 384) dark++;
    }
    return { colours: colours.size, dark };
  }, shot.toString('base64'));
  check(stats.colours > 50 && stats.dark > 1000, `the screenshot is not blank (${stats.colours} colours, ${stats.dark} dark pixels)`);
  // Scrubbing moves every view to that instant; the speed control is there.
  await page.click('button.play');   // pause
  await page.evaluate(() => {
    const r = document.querySelector('input.scrub');
    r.value = 3.0;
    r.dispatchEvent(new Event('input'));
  });
  s = await page.evaluate(() => window.llanimReport.state());
  check(Math.abs(s.time - 3.0) < 0.05 && !s.playing, `scrubbed to 3.0 s, at ${s.time}`);
  for (const v of s.views) check(Math.abs(v.frame - 90) <= 1, `${v.label}: frame ${v.frame} at 3.0 s`);
  check(await page.locator('select.speed option').count() === 5, 'five playback speeds');
  // The shaded body: every view in WebGL, with its segments; the ground truth's canvas (the
  // backdrop of background and floor is its CSS background, so a screenshot of the element is
  // what the viewer sees) has the body's blue, the floor's tiles, the shadow, hands and head; the
  // picture at 1.0 s is not the one at 4.0 s.
  for (const v of s.views) check(v.webgl && v.segments > 40, `${v.label}: drawn in WebGL as ${v.segments} segments`);
  // The json's name rules, the first that matches winning ('forearm' before 'arm', 'upleg' before
  // 'leg'; the face and GENEA's body_world, the floor point under the hips, hidden).
  const classes = await page.evaluate(() => ['b_r_forearm', 'b_l_arm_twist', 'b_l_upleg', 'b_l_leg', 'b_jaw', 'b_l_eye',
                                             'b_head', 'b_r_index2', 'b_l_wrist', 'b_spine3', 'Hips', 'LeftFoot', 'body_world']
                                               .map((n) => window.LlanimWeb.jointPart(n)));
  check(JSON.stringify(classes) === JSON.stringify(['arm_lower', 'arm_upper', 'leg_upper', 'leg_lower', 'hidden', 'hidden', 'head',
                                                    'finger', 'hand', 'torso', 'torso', 'foot', 'hidden']),
        `joint classes from the json's rules: ${classes.join(', ')}`);
  const gtCanvas = page.locator('.view canvas').first();
  const atTime = async (t, file) => {
    await page.evaluate((t) => {
      const r = document.querySelector('input.scrub');
      r.value = t;
      r.dispatchEvent(new Event('input'));
    }, t);
    return gtCanvas.screenshot({ path: path.join(work, file) });
  };
  const p1 = await pixelClasses(page, await atTime(1.0, 'view-1s.png'));
  const p4 = await pixelClasses(page, await atTime(4.0, 'view-4s.png'));
  const { rgb: _pixels, ...counts } = p1;
  check(p1.body > 0.03 * p1.pixels, `the body's colour covers the figure: ${JSON.stringify(counts)}`);
  check(p1.floor > 0.2 * p1.pixels, `the floor's tiles fill the lower view: ${JSON.stringify(counts)}`);
  check(p1.shadow > 150, `the body casts a shadow on the floor: ${JSON.stringify(counts)}`);
  check(p1.skin > 30, `hands and head in their colour: ${JSON.stringify(counts)}`);
  let moved = 0;
  for (let i = 0; i < p1.rgb.length; i++) if (Math.abs(p1.rgb[i] - p4.rgb[i]) > 24) moved++;
  check(moved > 150, `the picture changes between 1.0 s and 4.0 s of the clip (${moved} channel values)`);
  const terms = await page.evaluate(() => [...document.querySelectorAll('canvas.chart')].map((c) => c.dataset.term));
  for (const t of ['loss', 'rot', 'pos', 'vel', 'acc', 'kinetic', 'val_loss'])
    check(terms.includes(t), `a training curve of ${t} (charts: ${terms.join(', ')})`);
  check(await page.locator('#metrics table').count() === 2, 'the sweep table and the evaluation table');
  check(await page.locator('#speed-histogram').count() === 1, 'the joint-speed distributions on one chart');
  const maps = await page.evaluate(() => [...document.querySelectorAll('canvas.gac-map')].map((c) => c.dataset.system));
  check(maps.length === 3 && maps[0] === 'real motion', `the coverage maps of the real motion and both runs: ${maps.join(', ')}`);
  const caption = await page.evaluate(() => document.querySelector('.caption').textContent);
  check(typeof caption === 'string', 'a caption track');
  await page.selectOption('#clip', 'val_2023_v0_001');
  await page.waitForFunction(() => window.llanimReport.ready && window.llanimReport.state().clip === 'val_2023_v0_001');
  check(true, 'switched clips');

  // ---- the study page ----
  const study = await context.newPage();
  study.on('pageerror', (e) => errors.push(`study: ${e.message}`));
  await study.goto('file://' + path.join(work, 'study/index.html'));
  await study.fill('#participant', 'browser-test');
  await study.click('#start');
  let attention = 0, answered = 0;
  for (let guard = 0; guard < 50; guard++) {
    await study.waitForFunction(() => window.llanimStudy.state().screen === 'done' ||
                                      (window.llanimStudy.state().stage !== null), null, { timeout: 20000 });
    const st = await study.evaluate(() => window.llanimStudy.state());
    if (st.screen === 'done') break;
    check(st.stage.views.length === 2 && st.stage.views.every((v) => v.joints === expectedJoints), 'two skeletons per pair');
    await study.click('button.play');
    let choice = answered % 5;
    if (st.attention_trial) {
      await study.waitForSelector('.attention:not([hidden])', { timeout: 20000 });
      const text = await study.textContent('.attention');
      const labels = await study.evaluate(() => window.LLANIM_STUDY.answers);
      choice = labels.findIndex((l) => text.includes('“' + l + '”'));
      check(choice >= 0, `the attention check names an answer: ${text}`);
      attention++;
    }
    await study.locator('input[name=answer]').nth(choice).check();
    await study.click('#next');
    answered++;
  }
  check(attention === 2, `two attention checks, saw ${attention}`);
  check(answered === 8, `six pairs and two checks, answered ${answered}`);
  const [download] = await Promise.all([study.waitForEvent('download'), study.click('#download')]);
  check(download.suggestedFilename() === 'responses_browser-test.csv', `download name ${download.suggestedFilename()}`);
  const csvPath = path.join(work, download.suggestedFilename());
  await download.saveAs(csvPath);
  const lines = fs.readFileSync(csvPath, 'utf8').trim().split('\n');
  check(lines[0] === 'participant,clip,left,right,response', `CSV header ${lines[0]}`);
  check(lines.length === 7, `six answers, got ${lines.length - 1}`);
  const sides = new Set(lines.slice(1).map((l) => l.split(',')[2]));
  check(sides.size >= 2, 'systems appear on the left in a randomised way');
  const out = run('study', '--responses', csvPath, '--out', 'study-analysis');
  const analysis = JSON.parse(fs.readFileSync(path.join(work, 'study-analysis/study.json'), 'utf8'));
  check(Object.keys(analysis.merit).length === 3, `llanim study read the three systems: ${out}`);
} finally {
  await context.close();
  fs.rmSync(profile, { recursive: true, force: true });
}

// Without WebGL the player draws the skeletons in 2D and still plays.
const profile2 = fs.mkdtempSync(path.join(os.tmpdir(), 'llanim-chromium-profile-'));
const plain = await chromium.launchPersistentContext(profile2, {
  executablePath: browserPath,
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-webgl',
         '--disable-3d-apis', '--autoplay-policy=no-user-gesture-required'],
});
try {
  const page = await plain.newPage();
  page.on('pageerror', (e) => errors.push(`report without WebGL: ${e.message}`));
  await page.goto('file://' + path.join(work, 'report/index.html'));
  await page.waitForFunction(() => window.llanimReport && window.llanimReport.ready, null, { timeout: 30000 });
  await page.click('button.play');
  await page.waitForTimeout(1000);
  const s = await page.evaluate(() => window.llanimReport.state());
  check(s.views.every((v) => !v.webgl && v.joints === expectedJoints && v.frame > 0),
        `2D fallback plays every skeleton: ${JSON.stringify(s.views)}`);
  // The same segments as thick lines in the json's colours: the body's blue, hands and head.
  const ink = await page.evaluate(({ body, skin }) => {
    const c = document.querySelector('.view canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const near = (i, rgb) => Math.abs(d[i] - rgb[0]) <= 3 && Math.abs(d[i + 1] - rgb[1]) <= 3 && Math.abs(d[i + 2] - rgb[2]) <= 3;
    let n = 0, m = 0;
    for (let i = 0; i < d.length; i += 4) {
      if (near(i, body)) n++;
      if (near(i, skin)) m++;
    }
    return { body: n, skin: m };
  }, { body: shown(style.color.body), skin: shown(style.color.hands) });
  check(ink.body > 2000 && ink.skin > 50, `the 2D body is drawn (${ink.body} pixels of the body's colour, ${ink.skin} of hands and head)`);
  await page.locator('.view canvas').first().screenshot({ path: path.join(work, 'view-2d.png') });
} finally {
  await plain.close();
  fs.rmSync(profile2, { recursive: true, force: true });
}
check(errors.length === 0, `page errors:\n${errors.join('\n')}`);
console.log(`browser tests: ${checks} checks passed (chromium ${browserPath}; outputs in ${work})`);
if (!process.env.LLANIM_BROWSER_OUT) fs.rmSync(work, { recursive: true, force: true });
