// Drives headless Chromium (Debian /usr/bin/chromium via playwright-core) through a lazyrig
// batch review page: counts the cards, opens the card of SCAN and checks its three.js mixer
// time advances, looks for any dialog or injected element, collects console errors, and
// saves a screenshot. Prints a JSON result.
// Usage: node run.mjs USER_DATA_DIR URL SCAN SCREENSHOT.png
import { chromium } from 'playwright-core';

const [userDataDir, url, scan, shot] = process.argv.slice(2);
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1200, height: 1000 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--no-first-run', '--use-angle=swiftshader',
         '--enable-unsafe-swiftshader', '--disable-background-networking', '--disable-component-update',
         '--disable-sync', '--disable-quic'],
});
const result = { console: [], dialogs: [], requests: [] };
try {
  const page = await context.newPage();
  page.on('console', (msg) => result.console.push({ type: msg.type(), text: msg.text() }));
  page.on('pageerror', (err) => result.console.push({ type: 'pageerror', text: String(err) }));
  page.on('dialog', async (d) => { result.dialogs.push(d.message()); await d.dismiss(); });
  page.on('request', (r) => result.requests.push(r.url()));
  await page.goto(url);
  await page.waitForFunction(() => window.lazyrigReview !== undefined, null, { timeout: 60000 });
  result.cards = await page.locator('details.card').count();
  result.names = await page.$$eval('details.card .name', (els) => els.map((e) => e.textContent));
  const card = page.locator('details.card').filter({ has: page.locator('.name', { hasText: scan }) }).first();
  await card.locator('summary').click();
  await page.waitForFunction((s) => { const v = window.lazyrigReview.viewers.get(s); return v && (v.error || (v.mixer && v.mixer.time > 0)); },
                             scan, { timeout: 120000 });
  const t1 = await page.evaluate((s) => ({ time: window.lazyrigReview.viewers.get(s).mixer?.time, error: window.lazyrigReview.viewers.get(s).error,
                                           clips: window.lazyrigReview.viewers.get(s).clips }), scan);
  await page.waitForTimeout(700);
  const t2 = await page.evaluate((s) => window.lazyrigReview.viewers.get(s).mixer?.time, scan);
  result.mixer = { first: t1.time, later: t2, error: t1.error, clips: t1.clips };
  result.injected = await page.evaluate(() => document.querySelectorAll('img[src="x"], img:not(.rig)').length);
  // the filters: hide every status but failed, then only low confidence
  await page.locator('input.status-filter[value="ok"]').uncheck();
  await page.locator('input.status-filter[value="refused"]').uncheck();
  result.shownFailedOnly = Number(await page.locator('#shown').textContent());
  await page.locator('input.status-filter[value="ok"]').check();
  await page.locator('input.status-filter[value="refused"]').check();
  await page.locator('#low-only').check();
  await page.locator('#low-thr').fill('1');
  result.shownLowBelow1 = Number(await page.locator('#shown').textContent());
  await page.locator('#low-only').uncheck();
  result.diffRows = await page.locator('#diff table.diff tbody tr').count();
  result.diffMoved = await page.$$eval('#diff tr.joint_moved td:nth-child(3)', (els) => els.map((e) => e.textContent));
  await page.evaluate(() => window.scrollTo(0, 0));
  if (shot) await page.screenshot({ path: shot, fullPage: false });
} finally {
  await context.close();
}
process.stdout.write(JSON.stringify(result));
