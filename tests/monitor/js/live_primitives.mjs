// Drives the live view page's trainer and player panels in Debian's headless
// Chromium (playwright-core, the system browser) against a run with a trainer
// and a player (the test starts the run once this page has subscribed: it
// prints {"event":"subscribed"}). Every wait is on a condition of the page's state
// (window.liveview) or its DOM, with a deadline.
//
//   node live_primitives.mjs PAGE_URL SCREENSHOT.png TICKS_AFTER
//
// 1. Waits until the NRMSE bars show one bar per primitive the trainer found.
// 2. Pauses, chooses the last primitive k and Play: waits until the bus
//    carries the OptionChoice back; steps TICKS_AFTER + 20: waits until the
//    player reports (metric "playing") the tick T from which it plays k and
//    the sensors are TICKS_AFTER past T.
// 3. Reset twice (paused): waits until the episodes panel shows both ended
//    episodes.
// Prints one JSON line with what the page showed; exits 1 (with the reason on
// stderr) when a condition is not met in time.
import { openPage } from "./browser.mjs";

const [url, screenshot, ticksAfterText] = process.argv.slice(2);
const ticksAfter = Number(ticksAfterText);
const { browser, page, result, fail, until } = await openPage({
  name: "live_primitives", screenshot, height: 1400, timeout: 120000 });

// A busy machine takes long to load the page and its modules. Once it has
// subscribed to the core topics, the test starts the run.
await page.goto(url, { timeout: 120000 });
await until("the page subscribed", () => window.liveview?.connected &&
                                        "metrics" in window.liveview.channels &&
                                        "episodes" in window.liveview.channels);
process.stdout.write(JSON.stringify({ event: "subscribed" }) + "\n");

// 1. The trainer's NRMSE, one bar per primitive.
result.primitives = await until("the trainer found primitives", () => window.liveview?.primitives);
result.nrmse = await until("the NRMSE bars show every primitive",
                           (k) => { const b = window.liveview.bars.nrmse;
                                    return b && b[0].length === k && { x: b[0], y: b[1] }; },
                           result.primitives);
result.nrmse_info = await page.textContent("#nrmse-info");
result.episodes_before = await page.evaluate(() => ({ list: window.liveview.episodes,
                                                      info: document.getElementById("reward-info").textContent }));

// 2. Pause (a lock-step run is fast; the page then has time), play the last
// primitive and step: the player says from which tick it plays it.
await until("Pause is enabled", () => !document.getElementById("pause").disabled);
await page.click("#pause");
const k = result.primitives - 1;
await until("Play is enabled", () => !document.getElementById("play").disabled &&
                                      document.getElementById("primitive").options.length > 0);
await page.selectOption("#primitive", String(k));
await page.click("#play");
result.sent = await page.evaluate(() => window.liveview.options.sent.at(-1));
result.option = await until("the bus carries the choice back",
                            (k) => window.liveview.options.seen?.option === k && window.liveview.options.seen, k);
await page.fill("#steps", String(ticksAfter + 20));
await page.click("#step");
result.playing = await until("the player reports what it plays",
                             (k) => window.liveview.options.playing?.option === k && window.liveview.options.playing, k);
result.player_text = await page.textContent("#player-echo");
await until("the run is past the switch", ([t, n]) => window.liveview.sensors.tick >= t + n,
            [result.playing.tick, ticksAfter]);

// 3. Two resets from the page: two ended episodes in the panel.
for (let i = 1; i <= 2; i++) {
  const ended = await page.evaluate(() => window.liveview.episodes.length);
  await until("Reset is enabled", () => !document.getElementById("reset").disabled);
  await page.click("#reset");
  await until(`episode end ${i} is shown`,
              (n) => window.liveview.episodes.length > n && window.liveview.bars.episodes?.[0].length > n, ended);
}
result.episodes = await page.evaluate(() => window.liveview.episodes);
result.episode_bars = await page.evaluate(() => window.liveview.bars.episodes);
result.reward_info = await page.textContent("#reward-info");
await page.screenshot({ path: screenshot });
result.statuses = await page.evaluate(() => window.liveview.statuses);
result.decode_errors = await page.evaluate(() => window.liveview.decodeErrors);
process.stdout.write(JSON.stringify(result) + "\n");
await browser.close();
