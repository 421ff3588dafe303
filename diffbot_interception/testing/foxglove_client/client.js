// An independent Foxglove WebSocket client for test/test_foxglove_live.py and
// benchmarks/bench_foxglove.py: @foxglove/ws-protocol's FoxgloveClient over a `ws` socket that
// asks for the SDK's subprotocol, CDR decoded by @foxglove/rosmsg2-serialization from the
// schemas the server advertises (parsed by @foxglove/rosmsg).  Nothing here comes from the
// project under test.
//
// usage: node client.js '<json options>'
//   url        ws://127.0.0.1:PORT
//   seconds    how long to stay connected after the first channel is advertised
//   decode     decode every message (default true); false only counts bytes
//   keep       topics whose receive times and header stamps are kept (default [])
//   subscribeDelay  [ms] from an advertisement to the subscription (default 100, see below)
//   param      optional {name, value, bad, at}: at `at` seconds get `name`, set it to `value`,
//              get it again, then set it to `bad` (which the node must refuse) and get it again;
//              subscribed to its updates from the start
// prints one JSON object on stdout when done: channels, counts, times, params, statuses.
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");

const SUBPROTOCOL = "foxglove.sdk.v1"; // FoxgloveClient.SUPPORTED_SUBPROTOCOL is the old one
const opts = JSON.parse(process.argv[2] || "{}");
const decode = opts.decode !== false;
const keep = new Set(opts.keep || []);
// Subscribe this long after an advertisement, as the Foxglove app does once a panel asks:
// foxglove-sdk 0.30.3 answers "Unknown channel ID" to a subscription that arrives within a
// few ms of the advertisement of a channel created while the client is connected (about one
// channel in five; reproduced with the SDK alone, no ROS), and that channel then stays silent.
const subscribeDelay = opts.subscribeDelay ?? 100; // [ms]
const out = {
  subprotocol: null, serverInfo: null, channels: {}, counts: {}, bytes: {}, errors: [],
  times: {}, stamps: {}, samples: {}, params: [], statuses: [], time: { count: 0, last: null },
};
const readers = new Map(); // channel id -> {topic, reader}
const nowMs = () => performance.timeOrigin + performance.now(); // epoch [ms]

const ws = new WebSocket(opts.url, [SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
let started = false;

let finished = false;
function finish() {
  if (finished) { return; }
  finished = true;
  client.close();
  const cpu = process.cpuUsage();
  out.cpuSeconds = (cpu.user + cpu.system) / 1e6;
  // exit once the whole result is written: a pipe takes 64 KiB at a time
  process.stdout.write(JSON.stringify(out) + "\n", () => process.exit(0));
}

ws.on("upgrade", (res) => { out.subprotocol = res.headers["sec-websocket-protocol"] || null; });
client.on("serverInfo", (info) => { out.serverInfo = info; });
client.on("status", (s) => { out.statuses.push({ level: s.level, message: s.message, t: nowMs() }); });
client.on("error", (e) => { out.errors.push(String(e && e.message ? e.message : e)); });
client.on("close", () => { if (started) { finish(); } });
client.on("time", (m) => { out.time.count += 1; out.time.last = m.timestamp.toString(); });
client.on("parameterValues", (m) => {
  out.params.push({ id: m.id || null, t: nowMs(), parameters: m.parameters });
});

client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.channels[ch.topic] = { id: ch.id, encoding: ch.encoding, schemaName: ch.schemaName,
      schemaEncoding: ch.schemaEncoding, schema: ch.schema };
    let reader = null;
    try {
      reader = new MessageReader(parse(ch.schema, { ros2: true }));
    } catch (e) {
      out.errors.push(`${ch.topic}: schema does not parse: ${e.message}`);
      continue;
    }
    readers.set(ch.id, { topic: ch.topic, reader });
    out.counts[ch.topic] = 0;
    out.bytes[ch.topic] = 0;
    setTimeout(() => client.subscribe(ch.id), subscribeDelay);
  }
  if (!started) {
    started = true;
    setTimeout(finish, opts.seconds * 1000);
    if (opts.param) {
      client.subscribeParameterUpdates([opts.param.name]); // updates come without an id
      setTimeout(parameterSequence, opts.param.at * 1000);
    }
  }
});

client.on("message", ({ subscriptionId, data }) => {
  // subscriptions are made in advertise order with ids 0, 1, ...: map back through the channel
  const entry = subsById.get(subscriptionId);
  if (!entry) { return; }
  const { topic, reader } = entry;
  out.counts[topic] += 1;
  out.bytes[topic] += data.byteLength;
  if (!decode) { return; }
  let msg;
  try {
    msg = reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  } catch (e) {
    out.errors.push(`${topic}: CDR does not decode: ${e.message}`);
    return;
  }
  if (keep.has(topic)) {
    (out.times[topic] ||= []).push(nowMs());
    const stamp = msg.header ? msg.header.stamp : null;
    (out.stamps[topic] ||= []).push(stamp ? stamp.sec + stamp.nanosec * 1e-9 : null);
    out.samples[topic] = summarise(msg);
  }
});

// FoxgloveClient numbers its subscriptions 0, 1, ... in the order subscribe() is called
const subsById = new Map();
const subscribe = client.subscribe.bind(client);
client.subscribe = (channelId) => {
  const id = subscribe(channelId);
  subsById.set(id, readers.get(channelId));
  return id;
};

function summarise(msg) {
  // a small, JSON-safe picture of one decoded message (numbers, strings, array lengths)
  return JSON.parse(JSON.stringify(msg, (k, v) => {
    if (typeof v === "bigint") { return Number(v); }
    if (ArrayBuffer.isView(v) || (Array.isArray(v) && v.length > 8)) { return { length: v.length }; }
    return v;
  }));
}

function parameterSequence() {
  const { name, value, bad } = opts.param;
  const steps = [
    () => client.getParameters([name], "get-before"),
    () => client.setParameters([{ name, value }], "set-good"),
    () => client.getParameters([name], "get-after-good"),
    () => client.setParameters([{ name, value: bad }], "set-bad"),
    () => client.getParameters([name], "get-after-bad"),
    () => client.getParameters([], "get-all"),
  ];
  steps.forEach((step, i) => setTimeout(step, i * 700));
}
