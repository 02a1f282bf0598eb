// The headless browser of the live view's page tests: Debian's Chromium driven by
// playwright-core, one page. `fail(why)` prints the reason, the page's state
// (window.liveview) and a screenshot, and exits 1; `until(what, fn, arg, timeout)` waits
// for a condition of the page with a deadline, returns its value and records when it held
// in result.timing_ms.
import { chromium } from "playwright-core";

export async function openPage({ name, screenshot, height, timeout }) {
  const browser = await chromium.launch({
    executablePath: process.env.DIREX_CHROMIUM ?? "/usr/bin/chromium",
    headless: true,
    // WebGL in software (SwiftShader): a test machine has no GPU.
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
  });
  const result = { timing_ms: {} };
  const page = await browser.newPage({ viewport: { width: 1280, height } });
  const fail = async (why) => {
    process.stderr.write(`${name}: ${why}\n`);
    try {
      const s = await page.evaluate(() => JSON.stringify({ ...window.liveview, server: undefined }));
      process.stderr.write(`page state: ${s.slice(0, 4000)}\n`);
      await page.screenshot({ path: screenshot });
    } catch (e) {
      process.stderr.write(`no page state: ${e.message}\n`);
    }
    await browser.close();
    process.exit(1);
  };
  page.on("console", (m) => process.stderr.write(`console ${m.type()}: ${m.text()}\n`));
  page.on("pageerror", (e) => process.stderr.write(`page error: ${e.message}\n`));
  const t0 = Date.now();
  async function until(what, fn, arg, deadline = timeout) {
    try {
      const handle = await page.waitForFunction(fn, arg, { timeout: deadline, polling: 20 });
      result.timing_ms[what] = Date.now() - t0;
      return await handle.jsonValue();
    } catch (e) {
      await fail(`timed out waiting until ${what}`);
    }
  }
  return { browser, page, result, fail, until };
}
