// Drives the live view page's runtime parameter and primitive controls in
// Debian's headless Chromium (playwright-core, the system browser) against a
// running bridge and run. Every wait is on a condition of the page's state
// (window.liveview) or its DOM, with a deadline.
//
//   node live_params.mjs PAGE_URL SCREENSHOT.png EPS_C BAD_EPS_C
//
// Sets controller.eps_c to EPS_C from the page, waits for the controller's
// reply and for controller_state to show the value, then sets BAD_EPS_C and
// waits for the refusal on the page; chooses primitive 0 on `options` and
// waits until the bus carries it back. Prints one JSON line with what the
// page showed; exits 1 (with the reason on stderr) when a condition is not
// met in time.
import { openPage } from "./browser.mjs";

const [url, screenshot, good, bad] = process.argv.slice(2);
const { browser, page, result, fail, until } = await openPage({
  name: "live_params", screenshot, height: 1100, timeout: 45000 });
const replies = () => page.evaluate(() => window.liveview.params.replies.length);

// A busy machine takes long to load the page and its modules.
await page.goto(url, { timeout: 120000 });
await until("controller_state shows the parameters",
            () => window.liveview?.params.eps_c !== null && window.liveview.tle.points >= 20);
await until("the parameter controls are enabled",
            () => !document.getElementById("set-eps_c").disabled && !document.getElementById("play").disabled);
result.before = await page.evaluate(() => ({ ...window.liveview.params, requests: undefined }));

// A value in range: accepted, from the next tick on.
let n = await replies();
await page.fill("#value-eps_c", good);
await page.click("#set-eps_c");
const accepted = await until("the controller's reply is shown",
                             (k) => window.liveview.params.replies.length > k &&
                                    window.liveview.params.replies[k], n);
result.accepted = accepted;
result.accepted_text = await page.textContent("#param-reply");
// controller_state of the effective tick or later shows it.
result.in_force = await until("controller_state shows the new eps_c",
                              ([t, v]) => { const p = window.liveview.params;
                                            return p.tick >= t && p.eps_c === v &&
                                                   { tick: p.tick, eps_c: p.eps_c }; },
                              [accepted.effective_tick, Number(good)]);
await until("the table shows it", (v) => document.getElementById("now-eps_c").textContent === String(v),
            Number(good));

// Out of range: refused, with the controller's reason on the page.
n = await replies();
await page.fill("#value-eps_c", bad);
await page.click("#set-eps_c");
result.refused = await until("the refusal is shown",
                             (k) => window.liveview.params.replies.length > k &&
                                    window.liveview.params.replies[k], n);
result.refused_text = await page.textContent("#param-reply");
result.refused_class = await page.getAttribute("#param-reply", "class");
const ticks = await page.evaluate(() => window.liveview.params.tick);
await until("a later controller_state", (t) => window.liveview.params.tick > t + 5, ticks);
result.after_refusal = await page.evaluate(() => window.liveview.params.eps_c);
await page.screenshot({ path: screenshot });

// A primitive chosen on `options`: the bus carries it back to the page.
await page.selectOption("#primitive", "0");
await page.click("#play");
result.option = await until("the bus carries the choice back",
                            () => window.liveview.options.seen);
result.statuses = await page.evaluate(() => window.liveview.statuses);
result.decode_errors = await page.evaluate(() => window.liveview.decodeErrors);
process.stdout.write(JSON.stringify(result) + "\n");
await browser.close();
