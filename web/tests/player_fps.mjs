// Measures the report's players in headless chromium (software WebGL, as on a machine without a
// GPU): frames per second of the render loop while a clip plays, and a screenshot of the page.
//   node web/tests/player_fps.mjs REPORT_DIR [OUT_PNG] [SECONDS]
// Prints the views, the loop's frames per second (requestAnimationFrame callbacks completed per
// second of wall clock while playing) and the mean time one Stage.update takes.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const dir = path.resolve(process.argv[2]);
const png = process.argv[3] || '';
const seconds = parseFloat(process.argv[4] || '4');
const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'llanim-fps-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.LLANIM_CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-dev-shm-usage',
         '--autoplay-policy=no-user-gesture-required'],
  viewport: { width: 1280, height: 1000 },
});
try {
  const page = await context.newPage();
  page.on('pageerror', (e) => console.log(`page error: ${e.message}`));
  page.on('console', (m) => console.log(`console ${m.type()}: ${m.text()}`));
  await page.goto('file://' + path.join(dir, 'index.html'));
  await page.waitForFunction(() => window.llanimReport && window.llanimReport.ready, null, { timeout: 60000 });
  const views = (await page.evaluate(() => window.llanimReport.state())).views;
  console.log(`views: ${views.length} ${JSON.stringify(views)}`);
  await page.click('button.play');
  await page.waitForTimeout(500);
  const r = await page.evaluate(async (seconds) => {
    let frames = 0;
    const t0 = performance.now();
    const stage = document.querySelector('.stage');
    await new Promise((done) => {
      const tick = () => {
        frames++;
        if (performance.now() - t0 < seconds * 1000) requestAnimationFrame(tick);
        else done();
      };
      requestAnimationFrame(tick);
    });
    const s = window.llanimReport.state();
    return { fps: frames / ((performance.now() - t0) / 1000), time: s.time, draw: s.draw_ms };
  }, seconds);
  console.log(`render loop: ${r.fps.toFixed(1)} frames/s over ${seconds} s of playback (clock at ${r.time.toFixed(2)} s); mean draw of all views per update ${r.draw === undefined ? 'n/a' : r.draw.toFixed(1) + ' ms'}`);
  if (png) {
    await page.click('button.play');
    await page.evaluate(() => {
      const s = document.querySelector('input.scrub');
      s.value = 2.0;
      s.dispatchEvent(new Event('input'));
    });
    await page.locator('#motion').screenshot({ path: png });
    console.log(`screenshot: ${png}`);
  }
} finally {
  await context.close();
  fs.rmSync(profile, { recursive: true, force: true });
}
