// Read one MCAP file with Foxglove's JavaScript readers and decode every ROS 2 message in it.
// Prints one JSON line: {"messages": n, "decoded": n, "failures": [..], "topics": {topic: count}}.
// Used by test/rosbag/test_js_reader.py; the readers are pinned in package.json (npm ci).
import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const path = process.argv[2];
const reader = new McapStreamReader({ validateCrcs: true });
reader.append(new Uint8Array(readFileSync(path)));
const schemas = new Map(), channels = new Map(), decoders = new Map();
const out = { messages: 0, decoded: 0, failures: [], topics: {} };
for (let record; (record = reader.nextRecord()); ) {
  if (record.type === "Schema") schemas.set(record.id, record);
  else if (record.type === "Channel") channels.set(record.id, record);
  else if (record.type === "Message") {
    const channel = channels.get(record.channelId);
    out.messages += 1;
    out.topics[channel.topic] = (out.topics[channel.topic] ?? 0) + 1;
    try {
      let decode = decoders.get(channel.id);
      if (!decode) {
        const schema = schemas.get(channel.schemaId);
        if (channel.messageEncoding !== "cdr" || schema.encoding !== "ros2msg")
          throw new Error(`encoding ${channel.messageEncoding}/${schema.encoding}`);
        const defs = parse(new TextDecoder().decode(schema.data), { ros2: true });
        const r = new MessageReader(defs);
        decode = (data) => r.readMessage(data);
        decoders.set(channel.id, decode);
      }
      decode(record.data);
      out.decoded += 1;
    } catch (e) {
      if (out.failures.length < 10) out.failures.push(`${channel.topic}: ${e.message}`);
    }
  }
}
console.log(JSON.stringify(out));
