// Independent check of a direx MCAP recording with the npm packages
// @mcap/core (container) and protobufjs (payloads, from the schema records'
// FileDescriptorSets). Prints one JSON object with per-topic counts.
//
//   node read_mcap.mjs indexed FILE   # through the summary and chunk indexes
//   node read_mcap.mjs stream FILE    # record by record; works on truncated files
import { readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor/index.js";

const [mode, file] = process.argv.slice(2);
const bytes = new Uint8Array(await readFile(file));
const schemas = new Map();   // id -> {name, type}
const channels = new Map();  // id -> channel
const topics = {};
const out = { mode, complete: false, error: null, total: 0, topics };

function addSchema(s) {
  if (s.encoding !== "protobuf") throw new Error(`schema ${s.name}: encoding ${s.encoding}`);
  const root = protobuf.Root.fromDescriptor(s.data);
  schemas.set(s.id, { name: s.name, type: root.lookupType(s.name) });
}

function onMessage(m) {
  const channel = channels.get(m.channelId);
  const schema = schemas.get(channel.schemaId);
  const t = (topics[channel.topic] ??= {
    schema: schema.name, count: 0, decoded: 0, decode_errors: 0, tick_sum: "0",
    publish_before_log: 0,
  });
  t.count++;
  out.total++;
  if (m.publishTime <= m.logTime) t.publish_before_log++;
  try {
    const msg = schema.type.toObject(schema.type.decode(m.data), { longs: String });
    t.decoded++;
    if (msg.tick !== undefined) t.tick_sum = (BigInt(t.tick_sum) + BigInt(msg.tick)).toString();
  } catch (e) {
    t.decode_errors++;
  }
}

try {
  if (mode === "indexed") {
    const readable = {
      size: async () => BigInt(bytes.length),
      read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
    };
    const reader = await McapIndexedReader.Initialize({ readable });
    for (const s of reader.schemasById.values()) addSchema(s);
    for (const c of reader.channelsById.values()) channels.set(c.id, c);
    for await (const m of reader.readMessages({ validateCrcs: true })) onMessage(m);
    out.complete = true;
    out.statistics_message_count = Number(reader.statistics?.messageCount ?? -1n);
  } else if (mode === "stream") {
    const reader = new McapStreamReader({ validateCrcs: true });
    reader.append(bytes);
    for (let r; (r = reader.nextRecord()); ) {
      if (r.type === "Schema") addSchema(r);
      else if (r.type === "Channel") channels.set(r.id, r);
      else if (r.type === "Message") onMessage(r);
    }
    out.complete = reader.done();
  } else {
    throw new Error(`unknown mode ${mode}`);
  }
} catch (e) {
  out.error = String(e?.message ?? e);
}
console.log(JSON.stringify(out));
