// The messages between a precompute node and an interact node, as plain C++ values, and
// their encoding. protocol/splitray.fbs is the wire format's one definition and
// protocol/README.md its description; nothing of flatbuffers shows here.
//
// decode() is the only way bytes from a peer become values: it verifies the buffer, then
// checks everything a later reader relies on (sizes against the limits, object ids
// against the scene, each layer's size), so that what it returns can be indexed without
// further checks. Anything else throws DecodeError.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <memory>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "core/camera.h"
#include "core/error.h"
#include "core/gbuffer.h"
#include "core/image.h"
#include "core/scene_desc.h"

namespace splitray::protocol {

// Peers must speak the same version; Hello carries it.
inline constexpr std::uint32_t kVersion = 7;
// The most views one ViewState may hold.
inline constexpr std::size_t kMaxViews = 64;
// The most candidate selections one Hints may name.
inline constexpr std::size_t kMaxCandidates = 8;
// The largest message a node accepts: the decoder's limit (Limits below), and every
// socket's (zmq_link.h), so that a peer cannot make a node hold a bigger one. A view
// state whose frames would not fit is refused when it arrives (frame_bytes), not after
// the precompute.
inline constexpr std::size_t kMaxMessageBytes = std::size_t{256} << 20;

enum class Role : std::uint8_t { Precompute = 0, Interact = 1, StateOwner = 2 };

// Sent first by both sides.
struct Hello {
  std::uint32_t protocol_version = kVersion;
  Role role = Role::Precompute;
  std::uint64_t scene_hash = 0;
  std::string name;  // for logs

  bool operator==(const Hello&) const = default;
};

struct View {
  std::uint32_t id = 0;
  Camera camera;
  int width = 0, height = 0;
  TileRows rows;  // the band of tile rows asked for; the default: the whole view

  bool operator==(const View&) const = default;
};

// The interact node's whole state, sent whole on every change with a higher version.
struct ViewStateMsg {
  std::uint64_t version = 0;
  std::vector<View> views;            // ids unique
  std::vector<ObjectId> selection;    // O: sorted, no duplicates
  std::vector<glm::mat4> transforms;  // of every object, by id
  int depth = 1;                      // 0..kMaxDepth
  bool held = false;                  // the interact node has R's G-buffer for it (a candidate)
  bool navigation = false;            // asked while the camera moves; a newer state not so cancels it

  bool operator==(const ViewStateMsg&) const = default;
};

// A G-buffer of one view for the ViewState of `state_version`. A decoded one has its
// gbuffer->state.selection and .transforms empty: the receiver fills them in from the
// ViewState it sent with that version (the frame does not repeat them). A candidate frame
// (hint_serial > 0) was computed for the Hints of that serial: its selection is sent (and
// decoded into gbuffer->state.selection), its transforms are the Hints'.
struct FrameMsg {
  std::uint64_t state_version = 0;
  std::uint32_t view_id = 0;
  float compute_ms = 0.0f;
  std::uint64_t sent_ns = 0;  // sender's steady clock
  std::shared_ptr<const GBuffer> gbuffer;
  std::uint64_t hint_serial = 0;
};

struct Heartbeat {
  std::uint64_t seq = 0;
  std::uint64_t sent_ns = 0;  // sender's steady clock

  bool operator==(const Heartbeat&) const = default;
};

// The right to send `frames` more frames.
struct Credit {
  std::uint32_t frames = 0;

  bool operator==(const Credit&) const = default;
};

// Counters since the session began.
struct Stats {
  std::uint64_t sent_ns = 0;
  std::uint64_t received = 0;         // messages received
  std::uint64_t dropped_invalid = 0;  // of those, refused by decode()
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_skipped = 0;  // computed but not sent (no credit, or superseded)
  std::uint64_t frames_received = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t bytes_received = 0;
  std::uint64_t precomputes = 0;
  float last_compute_ms = 0.0f;

  bool operator==(const Stats&) const = default;
};

// ErrorMsg::code values (README lists them too).
enum class ErrorCode : std::uint32_t {
  Other = 0,
  Malformed = 1,     // a message failed to decode
  WrongVersion = 2,  // Hello's protocol_version differs
  WrongScene = 3,    // Hello's scene_hash differs
  Inconsistent = 4,  // a message decoded but contradicts the session (sizes, ids)
  Internal = 5,      // the sender failed on its own (a precompute threw)
};

struct ErrorMsg {
  std::uint32_t code = 0;
  std::string message;

  bool operator==(const ErrorMsg&) const = default;
};

// The view rests: trace refinement passes for it while idle (splitray.fbs, Rest).
struct RestMsg {
  std::uint64_t serial = 0;
  std::uint64_t state_version = 0;
  std::vector<glm::mat4> transforms;  // of every object, by id
  std::uint32_t samples = 0;          // 0 or 1: the rest is over

  bool operator==(const RestMsg&) const = default;
};

// Selections likely next, for idle precomputes (splitray.fbs, Hints).
struct HintsMsg {
  std::uint64_t serial = 0;
  std::uint64_t state_version = 0;
  std::vector<glm::mat4> transforms;               // of every object, by id
  std::vector<std::vector<ObjectId>> candidates;   // newest first; each sorted, unique, not empty

  bool operator==(const HintsMsg&) const = default;
};

// Refinement pass `sample` of the Rest of `rest_serial`, for one view.
struct PassMsg {
  std::uint64_t rest_serial = 0;
  std::uint32_t view_id = 0;
  std::uint32_t sample = 0;
  float compute_ms = 0.0f;
  std::uint64_t sent_ns = 0;
  Image radiance;
};

// A wall's view has a frame of `version` ready to show; it showed `shown_version` (0:
// none since its last Ready) at `shown_ns` of its realtime clock (splitray.fbs, Ready).
struct ReadyMsg {
  std::uint32_t view = 0;
  std::uint64_t version = 0;
  std::uint64_t shown_version = 0;
  std::uint64_t shown_ns = 0;

  bool operator==(const ReadyMsg&) const = default;
};

// The state owner to a wall's views: show state `version` now (splitray.fbs, Swap).
struct SwapMsg {
  std::uint64_t version = 0;

  bool operator==(const SwapMsg&) const = default;
};

using Message = std::variant<Hello, ViewStateMsg, FrameMsg, Heartbeat, Credit, Stats, ErrorMsg, RestMsg, PassMsg,
                             HintsMsg, ReadyMsg, SwapMsg>;

// "hello", "view_state", "frame", "heartbeat", "credit", "stats", "error", "rest", "pass",
// "hints", "ready", "swap".
const char* kind_name(const Message& message);

enum class Compression { None, Lz4, Zstd };

std::vector<std::uint8_t> encode(const Hello& m);
std::vector<std::uint8_t> encode(const ViewStateMsg& m);
std::vector<std::uint8_t> encode(const Heartbeat& m);
std::vector<std::uint8_t> encode(const Credit& m);
std::vector<std::uint8_t> encode(const Stats& m);
std::vector<std::uint8_t> encode(const ErrorMsg& m);
std::vector<std::uint8_t> encode(const RestMsg& m);
std::vector<std::uint8_t> encode(const HintsMsg& m);
std::vector<std::uint8_t> encode(const ReadyMsg& m);
std::vector<std::uint8_t> encode(const SwapMsg& m);
// The radiance compressed as encode_frame compresses a layer.
std::vector<std::uint8_t> encode(const PassMsg& m, Compression compression);
// The G-buffer's layers, each compressed with `compression` (lz4 at its default level,
// zstd at level 1: a frame must leave soon). Layers that the compressor cannot take (over
// 2 GiB) or that would not shrink go uncompressed. Its selection and transforms are not
// sent. Throws splitray::Error if the G-buffer is inconsistent or too large for one message.
// `reuse`: an earlier frame's bytes, whose memory the new frame takes over. With
// hint_serial > 0, a candidate frame: the G-buffer's selection is sent too.
std::vector<std::uint8_t> encode_frame(const GBuffer& gbuffer, std::uint64_t state_version,
                                       std::uint32_t view_id, Compression compression, float compute_ms,
                                       std::uint64_t sent_ns, std::vector<std::uint8_t> reuse = {},
                                       std::uint64_t hint_serial = 0);
// The same bytes written straight into memory that `place(size)` returns for the
// message's exact size (a shared-memory ring's slot, at least `size` bytes): the layers
// are copied once, from the G-buffer into the slot. Returns the size.
std::size_t encode_frame_into(const GBuffer& gbuffer, std::uint64_t state_version, std::uint32_t view_id,
                              Compression compression, float compute_ms, std::uint64_t sent_ns,
                              const std::function<std::span<std::uint8_t>(std::size_t)>& place);
std::vector<std::uint8_t> encode(const FrameMsg& m, Compression compression);
// Sets the sent_ns of an encoded Frame, in place: a frame kept ready until there is
// credit says when it was sent. False (nothing changed) if `message` is not a Frame with
// a sent_ns (one encoded with sent_ns 0 leaves the field out).
bool stamp_sent(std::span<std::uint8_t> message, std::uint64_t sent_ns);

// What decode() accepts. object_count, light_count and scene_hash are the receiver's scene's.
struct Limits {
  std::size_t max_message_bytes = kMaxMessageBytes;
  int max_width = kMaxImageSide, max_height = kMaxImageSide;
  std::size_t object_count = 0;
  int light_count = 0;
  std::uint64_t scene_hash = 0;
  // The most a frame's layers may take once decompressed.
  std::size_t max_raw_bytes = std::size_t{4} << 30;
};

// The least bytes a frame of this size, depth and light count takes as a message: its
// layers uncompressed (a compressed layer is never sent bigger) with one node a pixel
// (sparse trees cost the rays traced, known only once traced), and the encoding's
// overhead. A view state is served only if each view's frame fits max_message_bytes so;
// a frame whose trees make it bigger is refused once computed.
std::size_t frame_bytes(int width, int height, int depth, int lights);

// The limits for a receiver of `scene`: its objects, lights and hash; the rest default.
Limits limits_for(const SceneDesc& scene);

class DecodeError : public Error {
 public:
  enum class Kind {
    Malformed,     // not a message: fails verification, truncated, bad compressed data
    Oversized,     // over a limit on bytes or sizes
    WrongVersion,  // a Hello of another protocol version
    WrongScene,    // a Hello for another scene
    Inconsistent,  // well-formed, but contradicts itself or the receiver's scene
  };
  DecodeError(Kind kind, const std::string& what) : Error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// "malformed", "oversized", "wrong_version", "wrong_scene", "inconsistent".
const char* kind_name(DecodeError::Kind kind);
// The ErrorMsg code to answer a refused message with.
ErrorCode error_code(DecodeError::Kind kind);

// Verifies and decodes one message; throws DecodeError with a one-line message naming
// what is wrong. A frame's uncompressed layers are read in place, without a copy, when
// `keep_alive` owns `bytes` and the layer is aligned for its type (the G-buffer then
// keeps `keep_alive` in GBuffer::external, and the bytes must not change while it lives);
// otherwise they are copied. Copied and decompressed layers go into `recycle` where given:
// memory of an earlier frame's layers that nothing holds any more (use_count() 1 before
// the call), so that a stream of frames does not pay for fresh pages each time.
Message decode(std::span<const std::uint8_t> bytes, const Limits& limits,
               std::shared_ptr<const void> keep_alive = {}, std::shared_ptr<GBufferLayers> recycle = {});

// A 64-bit FNV-1a hash of what both nodes must agree on about the scene: objects (names
// and meshes), materials, lights, groups, ambient and background; not transforms (the
// ViewState carries them) nor the camera. Stable across processes and runs.
std::uint64_t scene_hash(const SceneDesc& scene);
// The same 64-bit FNV-1a over a message's bytes: equal bytes, equal hash.
std::uint64_t message_hash(std::span<const std::uint8_t> bytes);

}  // namespace splitray::protocol
