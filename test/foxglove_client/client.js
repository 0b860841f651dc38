// Copyright 2026 The wheelflat_ros Authors
//
// Licensed under the Apache License, Version 2.0 (the "License");
// you may not use this file except in compliance with the License.
// You may obtain a copy of the License at
//
//     http://www.apache.org/licenses/LICENSE-2.0
//
// Unless required by applicable law or agreed to in writing, software
// distributed under the License is distributed on an "AS IS" BASIS,
// WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
// See the License for the specific language governing permissions and
// limitations under the License.

// The independent client of test/test_view.py: @foxglove/ws-protocol's FoxgloveClient over
// `ws`, the messages decoded with @foxglove/rosmsg and @foxglove/rosmsg2-serialization (what
// Foxglove and Lichtblick decode ros2msg/cdr channels with).  One JSON object per line on
// stdout.
//
//   node client.js URL --protocols P1,P2 [--subscribe T1,T2|all] [--seconds S] [--count]
//   node client.js URL --protocols P --cycles N
//
// The first form prints {"event":"open","protocol"}, the server's info, every advertised
// channel, then each message of the subscribed topics, decoded, for S seconds, and
// {"event":"done"}; with --count the messages are counted, not decoded, and the counts per
// topic come in {"event":"counts"} before "done" (tools/bench_view.py).  The second connects
// N times, each until the channels are advertised, subscribes to every channel at once, then
// disconnects, and prints {"event":"cycles","done":N}; an error or a status message from the
// server (a refused subscription) ends it with status 1.

"use strict";

const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");

function options(argv) {
  const out = { url: argv[0], protocols: [FoxgloveClient.SUPPORTED_SUBPROTOCOL],
                subscribe: [], seconds: 2, cycles: 0, count: false };
  for (let i = 1; i < argv.length; i += 2) {
    const [name, value] = [argv[i], argv[i + 1]];
    if (name === "--count") {
      out.count = true;
      i -= 1;
    } else if (name === "--protocols") out.protocols = value.split(",");
    else if (name === "--subscribe") out.subscribe = value.split(",").filter(Boolean);
    else if (name === "--seconds") out.seconds = Number(value);
    else if (name === "--cycles") out.cycles = Number(value);
    else throw new Error(`unknown option ${name}`);
  }
  return out;
}

function print(object) {
  process.stdout.write(JSON.stringify(object, (key, value) => {
    if (typeof value === "bigint") return value.toString();
    if (ArrayBuffer.isView(value)) return Array.from(value);
    return value;
  }) + "\n");
}

function connect(opts) {
  const ws = new WebSocket(opts.url, opts.protocols);
  const client = new FoxgloveClient({ ws });
  return { ws, client };
}

function watch(opts) {
  const { ws, client } = connect(opts);
  const readers = new Map();    // subscription id -> {topic, reader}
  const counts = {};
  let subscribed = false;
  client.on("open", () => print({ event: "open", protocol: ws.protocol }));
  client.on("error", (error) => print({ event: "error", message: String(error) }));
  client.on("close", (event) => print({ event: "close", code: event.code }));
  client.on("serverInfo", (info) => print({ event: "serverInfo", info }));
  client.on("status", (status) => print({ event: "status", status }));
  client.on("advertise", (channels) => {
    for (const channel of channels) {
      print({ event: "advertise", channel });
      if (opts.subscribe.includes(channel.topic) || opts.subscribe.includes("all")) {
        const reader = new MessageReader(parse(channel.schema, { ros2: true }));
        readers.set(client.subscribe(channel.id), { topic: channel.topic, reader });
        subscribed = true;
      }
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const entry = readers.get(subscriptionId);
    if (entry === undefined) return;
    if (opts.count) {
      counts[entry.topic] = (counts[entry.topic] ?? 0) + 1;
      return;
    }
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    print({ event: "message", topic: entry.topic, timestamp,
            message: entry.reader.readMessage(bytes) });
  });
  setTimeout(() => {
    if (opts.count) print({ event: "counts", counts });
    print({ event: "done", subscribed });
    client.close();
    setTimeout(() => process.exit(0), 200);
  }, opts.seconds * 1000);
}

function cycle(opts, done) {
  if (done === opts.cycles) {
    print({ event: "cycles", done });
    process.exit(0);
  }
  const { client } = connect(opts);
  let closed = false;
  const fail = (message) => {
    print({ event: "error", message: `cycle ${done}: ${message}` });
    process.exit(1);
  };
  const timer = setTimeout(() => fail("no channels within 10 s"), 10000);
  client.on("error", (error) => fail(String(error)));
  client.on("status", (status) => fail(`status ${JSON.stringify(status)}`));
  client.on("advertise", (channels) => {
    if (closed || channels.length === 0) return;
    closed = true;
    clearTimeout(timer);
    for (const channel of channels) client.subscribe(channel.id);   // at once, as fast as can be
    setTimeout(() => {               // time for a refusal ("Unknown channel ID") to come back
      client.close();
      cycle(opts, done + 1);
    }, 20);
  });
}

const opts = options(process.argv.slice(2));
if (opts.cycles > 0) cycle(opts, 0);
else watch(opts);
