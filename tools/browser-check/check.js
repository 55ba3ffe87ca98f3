#!/usr/bin/env node
// Real-browser check of a stepwise report page.
//
//   node check.js PAGE.html SCREENSHOT.png
//
// Opens PAGE.html in Debian's headless chromium (never a downloaded browser)
// and exits non-zero with one line on stderr when:
//   - the page throws (pageerror) or logs a console error;
//   - the page makes any request other than the file itself;
//   - there is no <canvas>, or a canvas is blank (all pixels equal to its
//     top-left pixel, or fewer than 0.5 % differ) after load, after pressing
//     play and after scrubbing (when the page has those controls);
//   - the page takes more than MAX_READY_MS to draw for the first time.
// On success prints one line "browser-check: ok ..." and saves a screenshot.
'use strict';

const fs = require('fs');
const os = require('os');
const path = require('path');
const { pathToFileURL } = require('url');

const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const MAX_READY_MS = Number(process.env.MAX_READY_MS || 1000);
const MIN_INK = 0.005; // fraction of pixels that must differ from the background

class CheckFailure extends Error {}

function fail(message) {
  throw new CheckFailure(String(message).split('\n')[0]);
}

function report(e) {
  const line = e instanceof CheckFailure ? e.message : 'browser error: ' + String(e && e.message ? e.message : e).split('\n')[0];
  process.stderr.write('browser-check: FAIL: ' + line + '\n');
  process.exitCode = 1;
}

async function main() {
  const [pagePath, shotPath] = process.argv.slice(2);
  if (!pagePath || !shotPath) fail('usage: check.js PAGE.html SCREENSHOT.png');
  if (!fs.existsSync(pagePath)) fail('no such page: ' + pagePath);
  if (!fs.existsSync(CHROMIUM)) fail('no browser at ' + CHROMIUM + ' (run run.sh to install chromium)');
  let chromium;
  try {
    ({ chromium } = require('playwright-core'));
  } catch (e) {
    fail('playwright-core is not installed here (run "npm ci" in tools/browser-check)');
  }

  const url = pathToFileURL(path.resolve(pagePath)).href;
  const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'stepwise-browser-check-'));
  const problems = [];
  let context;
  try {
    context = await chromium.launchPersistentContext(userDataDir, {
      executablePath: CHROMIUM,
      headless: true,
      args: [
        '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
        '--disable-background-networking', '--disable-component-update', '--disable-sync',
      ],
      viewport: { width: 1280, height: 900 },
      deviceScaleFactor: 1,
      offline: true,
      timeout: 60000,
    });
    const page = context.pages()[0] || (await context.newPage());
    page.setDefaultTimeout(20000);
    page.on('pageerror', (err) => problems.push('script error: ' + String(err.message || err)));
    page.on('console', (msg) => {
      if (msg.type() === 'error') problems.push('console error: ' + msg.text());
    });
    page.on('request', (req) => {
      if (req.url() !== url) problems.push('network request: ' + req.url());
    });
    // Nothing but the page itself may load; everything else is aborted.
    await context.route('**/*', (route) => {
      if (route.request().url() === url) return route.continue();
      return route.abort();
    });

    await page.goto(url, { waitUntil: 'load' });
    await page.waitForTimeout(200);
    const settle = () => page.waitForTimeout(150);
    const firstProblem = () => { if (problems.length) fail(problems[0]); };
    firstProblem();

    const timing = await page.evaluate(() => window.__stepwiseReport || null);
    const ready = timing ? timing.readyMs : null;
    const scriptMs = timing && typeof timing.scriptMs === 'number' ? timing.scriptMs : null;
    if (ready !== null && ready > MAX_READY_MS) fail('first draw took ' + Math.round(ready) + ' ms (limit ' + MAX_READY_MS + ' ms)');

    // Returns per canvas: fraction of pixels differing from the top-left pixel, and a hash.
    const inspect = () => page.evaluate(() => Array.from(document.querySelectorAll('canvas')).map((c) => {
      const out = { id: c.id || c.getAttribute('data-role') || 'canvas', w: c.width, h: c.height, ink: 0, hash: 0 };
      if (!c.width || !c.height) return out;
      const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
      let diff = 0, hash = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i] !== d[0] || d[i + 1] !== d[1] || d[i + 2] !== d[2] || d[i + 3] !== d[3]) diff++;
        hash = (hash * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) | 0;
      }
      out.ink = diff / (d.length / 4);
      out.hash = hash;
      return out;
    }));
    const requireInk = (canvases, when) => {
      if (canvases.length === 0) fail('the page has no <canvas> (' + when + ')');
      for (const c of canvases) {
        if (c.ink < MIN_INK) {
          fail('canvas "' + c.id + '" is blank ' + when + ' (' + (100 * c.ink).toFixed(2) + ' % non-background pixels)');
        }
      }
    };

    const atLoad = await inspect();
    requireInk(atLoad, 'after load');

    const play = await page.$('[data-role=play]');
    const scrub = await page.$('[data-role=scrub]');
    let moved = 'no controls';
    if (play) {
      await play.click();
      await page.waitForTimeout(700);
      firstProblem();
      const playing = await inspect();
      requireInk(playing, 'after pressing play');
      await play.click(); // pause again
      moved = sameWalker(atLoad, playing) ? 'static' : 'animates';
      if (moved === 'static') fail('pressing play did not change the walker canvas');
    }
    if (scrub) {
      for (const where of [0.37, 0.81]) {
        await scrub.evaluate((el, u) => {
          const lo = parseFloat(el.min), hi = parseFloat(el.max);
          el.value = String(lo + u * (hi - lo));
          el.dispatchEvent(new Event('input', { bubbles: true }));
        }, where);
        await settle();
        firstProblem();
        requireInk(await inspect(), 'after scrubbing to ' + Math.round(where * 100) + ' %');
      }
    }
    firstProblem();
    fs.mkdirSync(path.dirname(path.resolve(shotPath)), { recursive: true });
    await page.screenshot({ path: shotPath, fullPage: true });
    firstProblem();
    const size = fs.statSync(pagePath).size;
    process.stdout.write('browser-check: ok ' + pagePath + ' (' + (size / 1024).toFixed(0) + ' kB, ' +
      atLoad.length + ' canvases, first draw at ' + (ready === null ? '?' : Math.round(ready) + ' ms') +
      (scriptMs === null ? '' : ' of which script ' + Math.round(scriptMs) + ' ms') +
      ', ' + moved + ') -> ' + shotPath + '\n');
  } finally {
    if (context) await context.close().catch(() => {});
    fs.rmSync(userDataDir, { recursive: true, force: true });
  }
}

function sameWalker(a, b) {
  // the first canvas tagged as a walker (or the first canvas) must change while playing
  const ia = a.findIndex((c) => c.id === 'walker');
  const i = ia >= 0 ? ia : 0;
  return a[i] && b[i] && a[i].hash === b[i].hash;
}

main().catch(report);
