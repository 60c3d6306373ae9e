// What the protocol's encoders and decoders share between their files: messages.cpp (the
// envelope: each message's encoding, the decode dispatch, the small messages) and
// frame_codec.cpp (the Frame and Pass layers and their compression). Internal to
// protocol/: it names the generated wire types, which messages.h keeps out of sight.
#pragma once

#include <bit>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "splitray_generated.h"

namespace splitray::protocol::detail {

// Layers and transforms travel as the host's bytes; the wire is little-endian.
static_assert(std::endian::native == std::endian::little, "the wire format is little-endian");
static_assert(sizeof(glm::vec3) == 12 && sizeof(glm::mat4) == 64, "glm types must be packed");

namespace fb = flatbuffers;
using Kind = DecodeError::Kind;

[[noreturn]] void fail(Kind kind, const std::string& what);

wire::Camera to_wire(const Camera& c);
Camera from_wire(const wire::Camera& c);
std::uint32_t to_uint(int v, const char* what);

// The message of body `body`, its bytes copied out of the builder.
template <class T>
std::vector<std::uint8_t> finish(fb::FlatBufferBuilder& b, wire::Body type, fb::Offset<T> body) {
  const auto root = wire::CreateMessage(b, type, body.Union());
  wire::FinishMessageBuffer(b, root);
  if (b.GetSize() >= FLATBUFFERS_MAX_BUFFER_SIZE) throw Error("message too large to encode");
  const std::uint8_t* p = b.GetBufferPointer();
  return {p, p + b.GetSize()};
}

// A width and height from the wire: neither empty nor beyond the limits.
void check_size(std::uint32_t width, std::uint32_t height, const Limits& limits, const std::string& what);
// A selection from the wire: sorted, unique, every id one of the scene's.
std::vector<ObjectId> decode_selection(const fb::Vector<std::uint32_t>* in, const Limits& limits);

// The frame codec's decoders, which decode() hands those bodies to.
PassMsg decode_pass(const wire::Pass& p, const Limits& limits);
FrameMsg decode_frame(const wire::Frame& f, const Limits& limits, std::shared_ptr<const void> keep_alive,
                      std::shared_ptr<GBufferLayers> recycle);

}  // namespace splitray::protocol::detail
