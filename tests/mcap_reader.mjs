// Independent MCAP reader for tests/test_logbook.py: the TypeScript @mcap/core reader
// (indexed, via the summary section) plus a full streaming pass (every record, CRCs checked).
// Usage: node tests/mcap_reader.mjs FILE.mcap
// Prints one JSON object: {"indexed": {topic: count}, "stream": {topic: count},
//   "statistics": {topic: count}, "schemas": {topic: [name, encoding]}, "metadata": [names],
//   "attachments": [names], "json_errors": n, "messages": n}
// Every message's data is parsed with JSON.parse (strict: NaN/Infinity would fail and count).
import { open, readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";

const decompressHandlers = {
  zstd: (buffer, size) => {
    const out = decompress(buffer, new Uint8Array(Number(size)));
    return out;
  },
};

const file = process.argv[2];
if (!file) {
  console.error("usage: node mcap_reader.mjs FILE.mcap");
  process.exit(2);
}

const handle = await open(file, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, size) => {
    const buf = new Uint8Array(Number(size));
    const { bytesRead } = await handle.read(buf, 0, Number(size), Number(offset));
    if (bytesRead !== Number(size)) throw new Error(`short read at ${offset}`);
    return buf;
  },
};

const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const decoder = new TextDecoder();
const indexed = {};
const schemas = {};
let jsonErrors = 0;
let messages = 0;
for await (const msg of reader.readMessages({ validateCrcs: true })) {
  const ch = reader.channelsById.get(msg.channelId);
  indexed[ch.topic] = (indexed[ch.topic] ?? 0) + 1;
  messages += 1;
  try {
    JSON.parse(decoder.decode(msg.data));
  } catch {
    jsonErrors += 1;
  }
}
for (const ch of reader.channelsById.values()) {
  const s = reader.schemasById.get(ch.schemaId);
  schemas[ch.topic] = [s.name, s.encoding, ch.messageEncoding];
}
const statistics = {};
if (reader.statistics) {
  for (const [id, n] of reader.statistics.channelMessageCounts) {
    statistics[reader.channelsById.get(id).topic] = Number(n);
  }
}
const metadata = [];
for await (const m of reader.readMetadata()) metadata.push(m.name);
const attachments = [];
for await (const a of reader.readAttachments()) attachments.push(a.name);
await handle.close();

// Streaming pass over the whole file, independent of the summary/index.
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(await readFile(file));
const topicsById = new Map();
const streamCounts = {};
let footer = false;
for (let rec; (rec = stream.nextRecord()); ) {
  if (rec.type === "Channel") topicsById.set(rec.id, rec.topic);
  else if (rec.type === "Message") {
    const t = topicsById.get(rec.channelId);
    streamCounts[t] = (streamCounts[t] ?? 0) + 1;
  } else if (rec.type === "Footer") footer = true;
}
if (!stream.done() || !footer) {
  console.error("stream reader did not reach the footer");
  process.exit(1);
}

console.log(JSON.stringify({
  indexed, stream: streamCounts, statistics, schemas, metadata, attachments,
  json_errors: jsonErrors, messages, library: reader.header.library, profile: reader.header.profile,
}));
