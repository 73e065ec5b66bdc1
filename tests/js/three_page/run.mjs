// Drives headless Chromium (Debian /usr/bin/chromium via playwright-core) through the glTF
// page and prints its JSON result; saves a screenshot when a path is given.
// Usage: node run.mjs USER_DATA_DIR URL [SCREENSHOT.png]
import { chromium } from 'playwright-core';

const [userDataDir, url, shot] = process.argv.slice(2);
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 640, height: 640 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--disable-quic'],
});
let result;
try {
  const page = await context.newPage();
  const logs = [];
  page.on('console', (msg) => logs.push(`${msg.type()}: ${msg.text()}`));
  page.on('pageerror', (err) => logs.push(`pageerror: ${err}`));
  await page.goto(url);
  await page.waitForFunction(() => window.__result !== undefined, null, { timeout: 300000 });
  result = await page.evaluate(() => window.__result);
  result.console = logs;
  if (shot) await page.screenshot({ path: shot });
} finally {
  await context.close();
}
process.stdout.write(JSON.stringify(result));
