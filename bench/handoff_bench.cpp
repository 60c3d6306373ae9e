// handoff_bench: what it costs to hand a G-buffer from the precompute node to the interact
// node. Encodes one frame of the demo with each compression (bytes per frame and per
// pixel, encode and decode times: into recycled layers, as a stream is decoded, and into
// fresh ones), and hands the uncompressed frame over a shared-memory ring (writer: encode
// straight into the slot and publish, as the precompute node does; reader: claim and
// decode in place), with and without the ring's checksum. Prints one JSON object.
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <unistd.h>

#include "bench/bench_common.h"
#include "protocol/messages.h"
#include "core/precompute.h"
#include "core/scene_builders.h"
#include "protocol/shm_ring.h"

namespace {

const char* kAbout =
    "Frame bytes per compression and the shared-memory hand-off time of one frame (median of N). Prints "
    "one JSON object. Defaults: demo, 1280x720, D=1, 10.";

}  // namespace

int main(int argc, char** argv) {
  using namespace splitray;
  using namespace splitray::bench;
  try {
    Options opt{.frames = 10};
    CLI::App app{kAbout, "handoff_bench"};
    add_common_options(app, opt);
    if (!parse(app, argc, argv)) return 0;
    const SceneDesc desc = load_scene(opt.scene);
    Scene scene(desc);
    const auto g = precompute(scene, scene.camera(), opt.width, opt.height, opt.depth, scene.desc().resolve("door"));
    protocol::Limits limits;
    limits.object_count = scene.object_count();
    limits.light_count = static_cast<int>(scene.lights().size());
    limits.scene_hash = protocol::scene_hash(desc);
    const double pixels = static_cast<double>(g->pixels());

    std::string compressions;
    std::vector<std::uint8_t> raw;
    for (auto [c, name] : {std::pair{protocol::Compression::None, "none"}, std::pair{protocol::Compression::Lz4, "lz4"},
                           std::pair{protocol::Compression::Zstd, "zstd"}}) {
      std::vector<double> enc, dec, dec_fresh;
      std::vector<std::uint8_t> bytes;
      // As the interact node decodes a stream: into the layers of a frame it let go.
      const auto recycled = std::make_shared<GBufferLayers>();
      for (int f = 0; f < std::max(3, opt.frames / 3); ++f) {
        auto t0 = Clock::now();
        bytes = protocol::encode_frame(*g, 1, 0, c, 0.0f, 0, std::move(bytes));
        enc.push_back(ms_since(t0));
        t0 = Clock::now();
        protocol::decode(bytes, limits);
        dec_fresh.push_back(ms_since(t0));
        t0 = Clock::now();
        protocol::decode(bytes, limits, {}, recycled);
        if (f > 0) dec.push_back(ms_since(t0));  // the first fills the recycled layers' pages
      }
      if (c == protocol::Compression::None) raw = bytes;
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "%s    \"%s\": {\"bytes\": %zu, \"bytes_per_pixel\": %.2f, \"encode_ms\": %.2f, \"decode_ms\": %.2f, "
                    "\"decode_fresh_ms\": %.2f}",
                    compressions.empty() ? "" : ",\n", name, bytes.size(), static_cast<double>(bytes.size()) / pixels,
                    median(enc), median(dec), median(dec_fresh));
      compressions += buf;
    }

    std::string rings;
    for (bool checksum : {false, true}) {
      const std::string name = "/splitray-bench-" + std::to_string(::getpid());
      auto writer = protocol::ShmRing::create(name, raw.size(), 3, checksum);
      auto reader = protocol::ShmRing::open(name);
      if (!reader) throw Error("cannot open the ring just made");
      std::vector<double> write_ms, read_ms;
      std::uint64_t seen = 0;
      for (int f = 0; f < opt.frames + 1; ++f) {
        auto t0 = Clock::now();
        const std::size_t size = protocol::encode_frame_into(
            *g, 1, 0, protocol::Compression::None, 0.0f, 0, [&](std::size_t n) { return writer.begin_write(n); });
        writer.publish(size);
        const double w = ms_since(t0);
        t0 = Clock::now();
        auto claim = reader->claim_latest(seen);
        if (!claim) throw Error("no frame to claim");
        seen = claim->sequence;
        const auto msg = protocol::decode(claim->bytes, limits, std::shared_ptr<const void>(&*reader, [](const void*) {}));
        const double r = ms_since(t0);
        if (f > 0) write_ms.push_back(w), read_ms.push_back(r);  // the first touches fresh pages
      }
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "%s    \"%s\": {\"encode_into_slot_and_publish_ms\": %.3f, \"claim_and_decode_ms\": %.3f, \"handoff_ms\": %.3f}",
                    rings.empty() ? "" : ",\n", checksum ? "checksum" : "no_checksum", median(write_ms),
                    median(read_ms), median(write_ms) + median(read_ms));
      rings += buf;
    }
    std::printf("{\n  \"benchmark\": \"handoff_bench\",\n  \"width\": %d,\n  \"height\": %d,\n  \"depth\": %d,\n"
                "  \"gbuffer_bytes_per_pixel\": %.2f,\n  \"frame\": {\n%s\n  },\n  \"shm\": {\n%s\n  }\n}\n",
                opt.width, opt.height, opt.depth, g->bytes_per_pixel(), compressions.c_str(), rings.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "handoff_bench: " << e.what() << '\n';
    return 1;
  }
}
