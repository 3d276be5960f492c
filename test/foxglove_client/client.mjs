// A Foxglove WebSocket client made of npm's @foxglove packages, for test/test_foxglove_server.py.
// node client.mjs URL TIMEOUT_S ASSET_URI [ASSET_URI ...] -> one JSON line on stdout: what the server offered.
// It offers the subprotocols foxglove.sdk.v1 (the SDK server's) and foxglove.websocket.v1 (the package's), lists the channels, subscribes to /odom, /map and /tf, decodes their CDR messages with the advertised
// ros2msg schemas, and fetches each asset URI. Exit 0 once all of that came, 1 on a timeout or an error.
// node client.mjs URL SECONDS --watch [TOPIC,TOPIC...]: subscribe to every channel (or those topics) for SECONDS
// or until SIGTERM, then print the message counts (a viewer watching a run: bench/bench_live.py).
import wsProtocol from "@foxglove/ws-protocol";   // CommonJS packages: their default export holds the names
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = serialization;

const [url, timeoutS, ...rest] = process.argv.slice(2);
const watch = rest[0] === "--watch";
const assets = watch ? [] : rest;
const watched = watch && rest[1] ? new Set(rest[1].split(",")) : null;
const result = { subprotocol: null, capabilities: [], channels: {}, decoded: {}, assets: {} };
const client = new FoxgloveClient({ ws: new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
const readers = new Map();   // subscription id -> [topic, MessageReader]
const wanted = ["/odom", "/map", "/tf"];

function done(code) {
  process.stdout.write(JSON.stringify(result) + "\n");
  client.close();
  process.exit(code);
}
function finished() {
  return wanted.every((t) => t in result.decoded) && assets.every((a) => a in result.assets);
}
setTimeout(() => done(watch ? 0 : 1), Number(timeoutS) * 1000);
process.on("SIGTERM", () => done(watch ? 0 : 1));
result.counts = {};

client.on("error", (error) => { result.error = String(error); done(1); });
client.on("serverInfo", (info) => {
  result.capabilities = info.capabilities;
  result.server = info.name;
  assets.forEach((uri, i) => client.fetchAsset(uri, i + 1));
});
client.on("advertise", (channels) => {
  for (const channel of channels) {
    result.channels[channel.topic] = { encoding: channel.encoding, schemaName: channel.schemaName,
                                       schemaEncoding: channel.schemaEncoding };
    if (watch ? (!watched || watched.has(channel.topic)) : wanted.includes(channel.topic)) {
      const reader = new MessageReader(parse(channel.schema, { ros2: true }));
      readers.set(client.subscribe(channel.id), [channel.topic, reader]);
    }
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const [topic, reader] = readers.get(subscriptionId);
  result.counts[topic] = (result.counts[topic] || 0) + 1;
  if (watch) return;
  const msg = reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  if (topic === "/odom") {
    const p = msg.pose.pose.position;
    result.decoded[topic] = { frame_id: msg.header.frame_id, child_frame_id: msg.child_frame_id, x: p.x, y: p.y };
  } else if (topic === "/tf") {
    result.decoded[topic] = msg.transforms.map((t) => ({ parent: t.header.frame_id, child: t.child_frame_id,
                                                         x: t.transform.translation.x, w: t.transform.rotation.w }));
  } else {
    result.decoded[topic] = { width: msg.info.width, height: msg.info.height, resolution: msg.info.resolution,
                              data: Array.from(msg.data) };
  }
  if (finished()) done(0);
});
client.on("fetchAssetResponse", (response) => {
  const uri = assets[response.requestId - 1];
  result.assets[uri] = response.status === 0 ? { status: "ok", bytes: response.data.byteLength }
    : { status: "error", error: response.error };
  if (finished()) done(0);
});
