// Opens a viewer.html from disk (file://) in Debian's Chromium, driven by playwright-core, and
// saves a screenshot per frame number: for each N, viewer.html#frame=N is loaded in a new
// page, and the shot is taken once the page says it drew frame N (body[data-frame="N"]).
// Prints JSON: { shots: [{ frame, path }], console: [...] }; exits 1 when the page reports an
// error (body[data-error]) or never draws the frame.
//
// usage: node screenshot.cjs VIEWER.html OUT_PREFIX N [N …]   (NODE_PATH at the node_modules)

const path = require('path');
const { pathToFileURL } = require('url');
const { chromium } = require('playwright-core');

const [page_path, prefix, ...frames] = process.argv.slice(2);

(async () => {
  const browser = await chromium.launch({
    executablePath: process.env.PSI_CHROMIUM || '/usr/bin/chromium',
    args: [
      '--no-sandbox',
      '--disable-gpu',
      '--use-angle=swiftshader',
      '--enable-unsafe-swiftshader',
      '--disable-quic',
      '--no-first-run',
      '--disable-background-networking',
      '--disable-component-update',
      '--disable-sync',
    ],
  });
  const console_lines = [];
  const shots = [];
  try {
    for (const frame of frames) {
      const page = await browser.newPage({ viewport: { width: 640, height: 480 } });
      page.on('console', (m) => console_lines.push(`${m.type()}: ${m.text()}`));
      page.on('pageerror', (e) => console_lines.push(`pageerror: ${e.message}`));
      const url = `${pathToFileURL(path.resolve(page_path)).href}#frame=${frame}`;
      await page.goto(url);
      await page.waitForSelector(`body[data-frame="${frame}"], body[data-error]`, { timeout: 120000 });
      const error = await page.evaluate(() => document.body.dataset.error || null);
      if (error) throw new Error(`the page reports: ${error}`);
      const label = await page.textContent('#label');
      const out = `${prefix}${frame}.png`;
      await page.screenshot({ path: out });
      shots.push({ frame: Number(frame), path: out, label });
      await page.close();
    }
  } catch (e) {
    console.error(`${e.message}\n${console_lines.join('\n')}`);
    process.exitCode = 1;
  } finally {
    await browser.close();
  }
  process.stdout.write(JSON.stringify({ shots, console: console_lines }));
})();
