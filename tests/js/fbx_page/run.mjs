// Drives headless Chromium (Debian /usr/bin/chromium via playwright-core): opens the FBX page
// once and runs every job of JOBS.json in it ({fbx, glb?, times}), printing a JSON list of the
// results on stdout. Usage: node run.mjs USER_DATA_DIR PAGE_URL JOBS.json
import { readFileSync } from 'node:fs';
import { chromium } from 'playwright-core';

const [userDataDir, pageUrl, jobsFile] = process.argv.slice(2);
const jobs = JSON.parse(readFileSync(jobsFile, 'utf8'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--disable-quic'],
});
const results = [];
try {
  const page = await context.newPage();
  let logs = [];
  page.on('console', (msg) => logs.push(`${msg.type()}: ${msg.text()}`));
  page.on('pageerror', (err) => logs.push(`pageerror: ${err}`));
  await page.goto(pageUrl);
  await page.waitForFunction(() => typeof window.lazyrigCheck === 'function', null, { timeout: 60000 });
  for (const job of jobs) {
    logs = [];
    const result = await page.evaluate((j) => window.lazyrigCheck(j.fbx, j.glb || null, j.times), job);
    if (job.screenshot) {
      result.rendered = await page.evaluate((j) => window.lazyrigRender(j.fbx, j.times), job);
      if (result.rendered === true) await page.locator('canvas').last().screenshot({ path: job.screenshot });
    }
    result.job = job;
    result.console = logs;
    results.push(result);
  }
} finally {
  await context.close();
}
process.stdout.write(JSON.stringify(results));
