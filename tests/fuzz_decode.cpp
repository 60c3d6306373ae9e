// libFuzzer entry point for protocol::decode(), the one place where a peer's bytes become
// values. Not part of the default build: compile it with -fsanitize=fuzzer,address,undefined
// and link splitray_protocol and splitray_core. test_protocol.cpp runs a bounded form of the
// same property (decode returns or throws DecodeError, nothing else) on every test run;
// messages from protocol::encode() make a good seed corpus.
#include <cstddef>
#include <cstdint>

#include "messages.h"
#include "scene_builders.h"

namespace {

const splitray::protocol::Limits& limits() {
  static const splitray::protocol::Limits l = [] {
    const splitray::SceneDesc demo = splitray::demo_scene();
    splitray::protocol::Limits out;
    out.object_count = demo.objects.size();
    out.light_count = static_cast<int>(demo.lights.size());
    out.scene_hash = splitray::protocol::scene_hash(demo);
    // Small enough that an input claiming huge layers is refused before it costs memory.
    out.max_width = out.max_height = 2048;
    out.max_raw_bytes = std::size_t{64} << 20;
    return out;
  }();
  return l;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    splitray::protocol::decode({data, size}, limits());
  } catch (const splitray::protocol::DecodeError&) {
    // A clean refusal. Any other exception escapes and is reported as a crash.
  }
  return 0;
}
