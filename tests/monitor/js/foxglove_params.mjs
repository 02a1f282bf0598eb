// The Foxglove WebSocket protocol's `parameters` capability from npm
// @foxglove/ws-protocol (the client Foxglove Studio's parameter panel uses)
// against the bridge of a running run, for the bridge tests:
//   1. getParameters until the controller's values are in force (after its
//      first controller_state), subscribeParameterUpdates for GOOD's name;
//   2. setParameters controller.eps_c = GOOD: the answer (parameterValues with
//      the request's id) has it, with no error status; the update comes too;
//   3. setParameters controller.eps_c = BAD: an error status with the
//      request's id and the controller's reason, the value stays GOOD;
//   4. setParameters controller.nope = 1: refused by the controller's list;
//   5. setParameters player.speed = 1: refused by the bridge (not the controller's);
//   6. every controller_state decoded (protobufjs from the advertised schema)
//      until one shows eps_c = GOOD.
// Prints one JSON line with what it saw; exits 1 (reason on stderr) when a
// step does not happen within its deadline.
//
//   node foxglove_params.mjs ws://127.0.0.1:PORT GOOD BAD
import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const [url, goodText, badText] = process.argv.slice(2);
const good = Number(goodText), bad = Number(badText);
const client = new FoxgloveClient({ ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });

const result = { statuses: [], updates: [] };
const waiters = [];  // {test, resolve}
const events = [];   // everything received, in order, for the waiters
let stateType = null, stateSubscription = null;
const inForce = { tick: null, eps_c: null };

function fail(why) {
  process.stderr.write(`foxglove_params: ${why}\n${JSON.stringify(result)}\n`);
  process.exit(1);
}
function seen(event) {
  events.push(event);
  for (const w of [...waiters]) {
    const v = w.test(event);
    if (v) {
      waiters.splice(waiters.indexOf(w), 1);
      w.resolve(v);
    }
  }
}
// The first event (past or future) for which `test` holds, within `ms`.
function until(what, test, ms = 30000) {
  for (const e of events) {
    const v = test(e);
    if (v) return Promise.resolve(v);
  }
  return new Promise((resolve) => {
    const w = { test, resolve };
    waiters.push(w);
    setTimeout(() => {
      if (waiters.includes(w)) fail(`timed out waiting until ${what}`);
    }, ms);
  });
}

client.on("error", (e) => fail(`client error: ${e?.message ?? e}`));
client.on("serverInfo", (info) => seen({ kind: "serverInfo", info }));
client.on("status", (s) => {
  result.statuses.push(s);
  seen({ kind: "status", status: s });
});
client.on("parameterValues", (v) => seen({ kind: "values", values: v }));
client.on("advertise", (channels) => {
  for (const c of channels) {
    if (c.topic !== "controller_state" || stateSubscription !== null) continue;
    stateType = protobuf.Root.fromDescriptor(Buffer.from(c.schema, "base64")).lookupType(c.schemaName);
    stateSubscription = client.subscribe(c.id);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  if (subscriptionId !== stateSubscription) return;
  const m = stateType.toObject(stateType.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength)),
                               { longs: Number, defaults: true });
  if (m.robot_id !== 0) return;
  Object.assign(inForce, { tick: m.tick, eps_c: m.eps_c });
  seen({ kind: "state", tick: m.tick, eps_c: m.eps_c });
});

const value = (values, name) => values.parameters.find((p) => p.name === name)?.value;
const answer = (id) => (e) => e.kind === "values" && e.values.id === id && e.values;
const errorOf = (id) => (e) => e.kind === "status" && e.status.id === id && e.status.level === 2 && e.status;

const info = await until("serverInfo", (e) => e.kind === "serverInfo" && e.info);
result.capabilities = info.capabilities;
if (!info.capabilities.includes("parameters")) fail(`no parameters capability: ${info.capabilities}`);

// 1. The values in force, once the controller has published.
// (The bridge keeps each controller_state before it forwards it.)
await until("a controller_state", (e) => e.kind === "state");
client.getParameters([], "get-before");
const before = await until("getParameters is answered", answer("get-before"));
result.before = Object.fromEntries(before.parameters.map((p) => [p.name, p.value]));
if (info.capabilities.includes("parametersSubscribe")) client.subscribeParameterUpdates(["controller.eps_c"]);

// 2. In range: accepted.
client.setParameters([{ name: "controller.eps_c", value: good }], "set-good");
const accepted = await until("setParameters good is answered", answer("set-good"));
result.accepted = { value: value(accepted, "controller.eps_c"),
                    error: events.find((e) => errorOf("set-good")(e))?.status.message ?? null };
result.update = (await until("the update is sent",
                             (e) => e.kind === "values" && e.values.id === undefined &&
                                    value(e.values, "controller.eps_c") === good && e.values)).parameters;
result.in_force = await until("controller_state shows it",
                              (e) => e.kind === "state" && e.eps_c === good && { tick: e.tick, eps_c: e.eps_c });

// 3. Out of range: the controller's reason, the value stays.
client.setParameters([{ name: "controller.eps_c", value: bad }], "set-bad");
const refused = await until("setParameters bad is answered", answer("set-bad"));
result.refused = { value: value(refused, "controller.eps_c"),
                   error: events.find((e) => errorOf("set-bad")(e))?.status.message ?? null };

// 4. Not a runtime parameter of the controller.
client.setParameters([{ name: "controller.nope", value: 1 }], "set-unknown");
await until("setParameters unknown is answered", answer("set-unknown"));
result.unknown = events.find((e) => errorOf("set-unknown")(e))?.status.message ?? null;

// 5. Not the controller's at all.
client.setParameters([{ name: "player.speed", value: 1 }], "set-other");
await until("setParameters other is answered", answer("set-other"));
result.other = events.find((e) => errorOf("set-other")(e))?.status.message ?? null;

client.getParameters(["controller.eps_c"], "get-after");
const after = await until("getParameters after", answer("get-after"));
result.after = value(after, "controller.eps_c");
process.stdout.write(JSON.stringify(result) + "\n", () => process.exit(0));
