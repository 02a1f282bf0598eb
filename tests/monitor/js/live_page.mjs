// Drives the live view page in Debian's headless Chromium (playwright-core,
// the system browser) against a running bridge and run. Every wait is on a
// condition of the page's state (window.liveview) with a deadline.
//
//   node live_page.mjs PAGE_URL SCREENSHOT.png
//
// Prints one JSON line: what the page plotted and drew while paused, and the
// ticks seen across pause, step and resume; exits 1 (with the reason on
// stderr) when a condition is not met in time.
import { openPage } from "./browser.mjs";

const [url, screenshot] = process.argv.slice(2);
const STEPS = 10;

// Waits for a condition on the page's state; returns its value.
const { browser, page, result, fail, until } = await openPage({
  name: "live_page", screenshot, height: 900, timeout: 60000 });
const sim = () => page.evaluate(() => window.liveview.health["direx-sim"] ?? null);
const tick = () => page.evaluate(() => window.liveview.sensors.tick);

// A busy machine takes long to load the page and its modules.
await page.goto(url, { timeout: 120000 });
await until("the TLE plot has data", () => window.liveview?.tle.points >= 20);
await until("the sim's health is shown", () => window.liveview.health["direx-sim"]?.counters);
await until("the controls are enabled", () => !document.getElementById("pause").disabled);
result.view_error = await page.evaluate(() => window.liveview.view.error);

// Pause: once the sim's heartbeat counts the control, simulated time stands.
const controls0 = (await sim()).counters.controls;
await page.click("#pause");
const h1 = await until("the sim counts the PAUSE",
                       (c) => { const h = window.liveview.health["direx-sim"];
                                return h && h.counters.controls > c && h; }, controls0);
const seq = h1.sequence;
const h2 = await until("a heartbeat after the pause",
                       (s) => { const h = window.liveview.health["direx-sim"]; return h.sequence > s && h; }, seq);
const pausedTick = await tick();
const h3 = await until("two more heartbeats",
                       (s) => { const h = window.liveview.health["direx-sim"]; return h.sequence > s + 1 && h; },
                       h2.sequence);
result.paused = { tick: pausedTick, tick_later: await tick(),
                  steps: h2.counters.steps, steps_later: h3.counters.steps };
if (result.paused.tick !== result.paused.tick_later || result.paused.steps !== result.paused.steps_later) {
  await fail(`time went on while paused: ${JSON.stringify(result.paused)}`);
}

// What the page shows while paused: the plot ends at the last tick, the 3D
// view at the last pose.
await until("the plot shows the paused tick", (t) => window.liveview.tle.tick === t, pausedTick);
result.plotted = await page.evaluate(() => window.liveview.tle);
result.pose = await page.evaluate(() => ({ tick: window.liveview.pose.tick,
                                           drawn: window.liveview.view.robots,
                                           frames: window.liveview.view.frames }));
result.motors = await page.evaluate(() => window.liveview.motors);
await page.screenshot({ path: screenshot });

// Step: exactly STEPS more samples, then it stands again.
await page.fill("#steps", String(STEPS));
await page.click("#step");
await until("the STEP's samples arrived", (t) => window.liveview.sensors.tick >= t, pausedTick + STEPS);
const hs = (await sim()).sequence;
await until("two heartbeats after the step",
            (s) => window.liveview.health["direx-sim"].sequence > s + 1, hs);
result.stepped = { tick: await tick() };

// Resume: simulated time goes on.
await page.click("#resume");
await until("time goes on after RESUME", (t) => window.liveview.sensors.tick > t + 50, pausedTick + STEPS);
result.resumed = { tick: await tick() };
result.counts = await page.evaluate(() => window.liveview.counts);
result.decode_errors = await page.evaluate(() => window.liveview.decodeErrors);
result.statuses = await page.evaluate(() => window.liveview.statuses);
process.stdout.write(JSON.stringify(result) + "\n");
await browser.close();
