// Reads a session log the way Foxglove's viewer does, with its TypeScript MCAP library, and
// reports what the viewer would reject. Usage: node check_log.mjs FILE.mcap
// Prints one JSON document; exits 0 when nothing is wrong, 1 otherwise.
import { readFile } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";

const TYPES = new Set(["boolean", "string", "number", "integer", "object", "array"]);

// The viewer's rules for a JSON schema (packages/mcap-support, parseJsonSchema): every
// object has "type": "object" and "properties", every property a type it knows, every
// array "items" with one.
function schemaProblems(schema, path) {
  const problems = [];
  if (schema.type !== "object") return [`${path}: "type" is ${JSON.stringify(schema.type)}, not "object"`];
  if (schema.properties === undefined || typeof schema.properties !== "object") {
    return [`${path}: an object without "properties"`];
  }
  for (const [name, field] of Object.entries(schema.properties)) {
    const at = `${path}.${name}`;
    if (!TYPES.has(field.type)) problems.push(`${at}: no usable "type" (${JSON.stringify(field.type)})`);
    else if (field.type === "object") problems.push(...schemaProblems(field, at));
    else if (field.type === "array") {
      const items = field.items ?? {};
      if (!TYPES.has(items.type) || items.type === "array") problems.push(`${at}: array items without a usable "type"`);
      else if (items.type === "object") problems.push(...schemaProblems(items, `${at}[]`));
    }
  }
  return problems;
}

// An integer beyond 2^53 loses precision in every JavaScript JSON reader.
function unsafeIntegers(text) {
  const found = [];
  JSON.parse(text, (key, value) => {
    if (typeof value === "number" && Number.isInteger(value) && !Number.isSafeInteger(value)) found.push(key);
    return value;
  });
  return found;
}

const bytes = await readFile(process.argv[2]);
const readable = {
  size: async () => BigInt(bytes.byteLength),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });
const report = { channels: {}, messages: 0, problems: [] };
const decoders = new Map();
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  const entry = { schema: schema?.name, encoding: channel.messageEncoding, messages: 0, problems: [] };
  report.channels[channel.topic] = entry;
  try {
    if (schema.encoding === "jsonschema") {
      entry.problems.push(...schemaProblems(JSON.parse(new TextDecoder().decode(schema.data)), schema.name));
      decoders.set(channel.id, (data) => {
        const text = new TextDecoder().decode(data);
        const unsafe = unsafeIntegers(text);
        if (unsafe.length) entry.problems.push(`integer beyond 2^53 in ${unsafe.join(", ")}`);
        return JSON.parse(text);
      });
    } else if (schema.encoding === "protobuf") {
      const type = protobufFromBinaryDescriptor(schema.data).lookupType(schema.name);
      decoders.set(channel.id, (data) => type.toObject(type.decode(data), { longs: String }));
    } else {
      entry.problems.push(`schema encoding ${schema.encoding} unknown to the viewer`);
    }
  } catch (error) {
    entry.problems.push(`schema does not parse: ${error.message}`);
  }
}
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const entry = report.channels[channel.topic];
  const decode = decoders.get(message.channelId);
  if (decode === undefined) continue;
  try {
    decode(message.data);
    entry.messages += 1;
    report.messages += 1;
  } catch (error) {
    entry.problems.push(`message ${message.sequence} does not decode: ${error.message}`);
  }
}
for (const [topic, entry] of Object.entries(report.channels)) {
  entry.problems = [...new Set(entry.problems)];
  report.problems.push(...entry.problems.map((p) => `${topic}: ${p}`));
}
console.log(JSON.stringify(report));
process.exit(report.problems.length ? 1 : 0);
