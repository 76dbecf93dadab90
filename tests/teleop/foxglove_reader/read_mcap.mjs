// Read a teleopit recording with Foxglove's own MCAP reader (@mcap/core, @mcap/support's decompressors)
// and check each Foxglove-schema message against Foxglove's published JSON schema (@foxglove/schemas).
// Prints one JSON summary; tests/teleop/test_foxglove_recording.py checks it.
//   node read_mcap.mjs SESSION.mcap
import { open } from "node:fs/promises";

import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import foxgloveSchemas from "@foxglove/schemas/jsonschema.js";
import Ajv from "ajv";

const path = process.argv[2];
const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, size) => {
    const buf = new Uint8Array(Number(size));
    const { bytesRead } = await handle.read(buf, 0, Number(size), Number(offset));
    if (bytesRead !== Number(size)) throw new Error(`${path}: short read at ${offset}: ${bytesRead} of ${size} bytes`);
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });

const ajv = new Ajv({ strict: false, allErrors: false });
const validators = {};
for (const [name, schema] of Object.entries(foxgloveSchemas)) {
  if (schema && typeof schema === "object" && typeof schema.title === "string") {
    validators[schema.title] = ajv.compile(schema);
  }
}

const decoder = new TextDecoder();
const channels = {};
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  channels[channel.id] = {
    topic: channel.topic,
    schema: schema?.name ?? "",
    schemaEncoding: schema?.encoding ?? "",
    schemaBytes: schema?.data.byteLength ?? 0,
    messageEncoding: channel.messageEncoding,
    messages: 0,
    invalid: 0,
    firstError: null,
  };
}
const last = {};
const first = {};
for await (const message of reader.readMessages()) {
  const ch = channels[message.channelId];
  ch.messages += 1;
  const value = JSON.parse(decoder.decode(message.data));
  first[ch.topic] ??= value;
  last[ch.topic] = value;
  const validate = validators[ch.schema];
  if (validate && !validate(value)) {
    ch.invalid += 1;
    ch.firstError ??= ajv.errorsText(validate.errors);
  }
}
await handle.close();

// The transform tree of the last /tf message: each child's parent, and which frames reach "world".
const parents = {};
for (const t of last["/tf"]?.transforms ?? []) parents[t.child_frame_id] = t.parent_frame_id;
const reachesWorld = {};
for (const frame of Object.keys(parents)) {
  let f = frame;
  for (let i = 0; i < 64 && f !== "world" && f in parents; i++) f = parents[f];
  reachesWorld[frame] = f === "world";
}

// World positions of the last /tf frames, composed along the tree (quaternions x, y, z, w).
const byChild = {};
for (const t of last["/tf"]?.transforms ?? []) byChild[t.child_frame_id] = t;
const rotate = (q, v) => {
  const { x, y, z, w } = q;
  const tx = 2 * (y * v.z - z * v.y), ty = 2 * (z * v.x - x * v.z), tz = 2 * (x * v.y - y * v.x);
  return { x: v.x + w * tx + (y * tz - z * ty), y: v.y + w * ty + (z * tx - x * tz), z: v.z + w * tz + (x * ty - y * tx) };
};
const mul = (a, b) => ({
  w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
  x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
  y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
  z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
});
const worldPose = (frame) => {
  if (frame === "world" || !(frame in byChild)) return { p: { x: 0, y: 0, z: 0 }, q: { x: 0, y: 0, z: 0, w: 1 } };
  const t = byChild[frame];
  const parent = worldPose(t.parent_frame_id);
  const r = rotate(parent.q, t.translation);
  return { p: { x: parent.p.x + r.x, y: parent.p.y + r.y, z: parent.p.z + r.z }, q: mul(parent.q, t.rotation) };
};
const worldPositions = {};
const worldRotations = {};
for (const frame of Object.keys(byChild)) {
  const pose = worldPose(frame);
  worldPositions[frame] = pose.p;
  worldRotations[frame] = pose.q;
}

const xr = first["/xr/raw"];
const body0 = xr?.poses_u?.body?.[0];
const out = {
  library: reader.header.library,
  profile: reader.header.profile,
  channels: Object.values(channels),
  foxgloveSchemasKnown: Object.keys(validators).length,
  tfParents: parents,
  tfReachesWorld: reachesWorld,
  tfWorldPositions: worldPositions,
  tfWorldRotations: worldRotations,
  firstLog: first["/log"] ?? null,
  lastLog: last["/log"] ?? null,
  firstTfTranslation: first["/tf"]?.transforms?.[0]?.translation ?? null,
  lastTfTranslation: last["/tf"]?.transforms?.[0]?.translation ?? null,
  sceneSpheres: last["/scene"]?.entities?.[0]?.spheres?.length ?? 0,
  sceneLinePoints: last["/scene"]?.entities?.[0]?.lines?.[0]?.points?.length ?? 0,
  xrBody0: body0 ?? null,
  xrBodyCount: xr?.poses_u?.body?.length ?? 0,
  xrHeadType: typeof xr?.poses_u?.head?.position?.y,
  imageBytes: first["/camera/neck/compressed"] ? Buffer.from(first["/camera/neck/compressed"].data, "base64").length : 0,
};
console.log(JSON.stringify(out));
