// A Foxglove WebSocket protocol client (npm @foxglove/ws-protocol over `ws`)
// for the bridge tests: subscribes to the given topics once they are
// advertised, decodes every message with protobufjs from the advertised
// schema, and prints JSON lines on stdout:
//   {"event":"subscribed","topics":[...],"advertised":[...],"server":{...}}
//   {"event":"counts","counts":{"sensors":N,...},"errors":0,...}   whenever they change
// Exits 0 on SIGTERM after a last counts line; exits 1 on a protocol error.
//
//   node foxglove_client.mjs ws://127.0.0.1:PORT sensors controller_state
//   node foxglove_client.mjs ws://127.0.0.1:PORT '*'     (every advertised topic)
import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, ...topics] = process.argv.slice(2);
const everything = topics.length === 1 && topics[0] === "*";
if (everything) topics.length = 0;
const client = new FoxgloveClient({
  ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]),
});

const subscriptions = new Map(); // subscription id -> {topic, type}
const counts = Object.fromEntries(topics.map((t) => [t, 0]));
const out = {
  event: "counts", counts, errors: 0, error_messages: [], ticks_out_of_order: 0,
  last_tick: {}, log_time_zero: 0,
};
const lastTick = {}; // topic/robot -> tick
let server = null;
let dirty = true;

function print(line) {
  process.stdout.write(JSON.stringify(line) + "\n");
}

client.on("serverInfo", (info) => {
  server = info;
});
client.on("error", (e) => {
  process.stderr.write(`foxglove client error: ${e?.message ?? e}\n`);
  process.exit(1);
});
client.on("status", (s) => process.stderr.write(`status ${s.level}: ${s.message}\n`));
client.on("advertise", (channels) => {
  for (const c of channels) {
    if (everything && !topics.includes(c.topic)) {
      topics.push(c.topic);
      counts[c.topic] = 0;
    }
    if (!topics.includes(c.topic)) continue;
    if (c.encoding !== "protobuf" || c.schemaEncoding !== "protobuf") {
      process.stderr.write(`channel ${c.topic}: encoding ${c.encoding}/${c.schemaEncoding}\n`);
      process.exit(1);
    }
    const root = protobuf.Root.fromDescriptor(Buffer.from(c.schema, "base64"));
    const type = root.lookupType(c.schemaName);
    subscriptions.set(client.subscribe(c.id), { topic: c.topic, type });
  }
  const subscribed = [...subscriptions.values()].map((s) => s.topic);
  if (topics.every((t) => subscribed.includes(t))) {
    print({ event: "subscribed", topics: subscribed, advertised: channels.map((c) => c.topic), server });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const s = subscriptions.get(subscriptionId);
  if (!s) return;
  try {
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    const msg = s.type.toObject(s.type.decode(bytes), { longs: Number, defaults: true });
    counts[s.topic]++;
    if (timestamp === 0n || timestamp === 0) out.log_time_zero++;
    if (msg.tick !== undefined) {
      const key = `${s.topic}/${msg.robot_id}`;
      if (lastTick[key] !== undefined && msg.tick <= lastTick[key]) out.ticks_out_of_order++;
      lastTick[key] = msg.tick;
      out.last_tick[s.topic] = msg.tick;
    }
  } catch (e) {
    out.errors++;
    if (out.error_messages.length < 5) out.error_messages.push(String(e.message ?? e));
  }
  dirty = true;
});

// Counts as they change, at most every 50 ms (the test waits for a line).
const timer = setInterval(() => {
  if (!dirty) return;
  dirty = false;
  print(out);
}, 50);

process.on("SIGTERM", () => {
  clearInterval(timer);
  client.close();
  // Writes to a pipe are asynchronous: exit once the last line is out.
  process.stdout.write(JSON.stringify(out) + "\n", () => process.exit(0));
});
