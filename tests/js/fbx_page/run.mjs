// Drives headless Chromium (Debian /usr/bin/chromium via playwright-core) through the FBX page
// once per URL, reusing one browser, and prints a JSON list of the page results on stdout.
// Usage: node run.mjs USER_DATA_DIR URL [URL ...]
import { chromium } from 'playwright-core';

const [userDataDir, ...urls] = process.argv.slice(2);
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--disable-quic'],
});
const results = [];
try {
  for (const url of urls) {
    const page = await context.newPage();
    const logs = [];
    page.on('console', (msg) => logs.push(`${msg.type()}: ${msg.text()}`));
    page.on('pageerror', (err) => logs.push(`pageerror: ${err}`));
    await page.goto(url);
    await page.waitForFunction(() => window.__result !== undefined, null, { timeout: 300000 });
    const result = await page.evaluate(() => window.__result);
    result.url = url;
    result.console = logs;
    results.push(result);
    await page.close();
  }
} finally {
  await context.close();
}
process.stdout.write(JSON.stringify(results));
