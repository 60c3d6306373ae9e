// The envelope: every message's encoding, the decode dispatch (a Frame's and a Pass's body go
// to frame_codec.cpp), the small messages' checks and the decoder's limits.
#include "protocol/messages.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "core/camera.h"
#include "protocol/codec_detail.h"

namespace splitray::protocol {

using namespace detail;

namespace detail {

void fail(Kind kind, const std::string& what) {
  throw DecodeError(kind, what);
}


// ---- Encoding ----

wire::Vec3 to_wire(const glm::vec3& v) {
  return {v.x, v.y, v.z};
}
glm::vec3 from_wire(const wire::Vec3& v) {
  return {v.x(), v.y(), v.z()};
}
std::vector<wire::Mat4> to_wire(const std::vector<glm::mat4>& in) {
  std::vector<wire::Mat4> out;
  out.reserve(in.size());
  for (const glm::mat4& t : in) out.emplace_back(fb::span<const float, 16>(&t[0][0], 16));
  return out;
}

wire::Camera to_wire(const Camera& c) {
  // A pinhole view's screen fields are zeros (the struct has them all the same).
  const Screen s = c.screen.value_or(Screen{glm::vec3(0.0f), glm::vec3(0.0f), glm::vec3(0.0f)});
  return {to_wire(c.eye),         to_wire(c.target),        to_wire(c.up),
          c.fov_deg,              c.screen.has_value(),     to_wire(s.lower_left),
          to_wire(s.lower_right), to_wire(s.upper_left)};
}
Camera from_wire(const wire::Camera& c) {
  Camera out{from_wire(c.eye()), from_wire(c.target()), from_wire(c.up()), c.fov_deg(), std::nullopt};
  if (c.off_axis())
    out.screen = Screen{from_wire(c.screen_lower_left()), from_wire(c.screen_lower_right()),
                        from_wire(c.screen_upper_left())};
  return out;
}

std::uint32_t to_uint(int v, const char* what) {
  if (v < 0) throw Error(std::string(what) + " is negative: " + std::to_string(v));
  return static_cast<std::uint32_t>(v);
}

// ---- Decoding ----

void check_size(std::uint32_t width, std::uint32_t height, const Limits& limits, const std::string& what) {
  if (width == 0 || height == 0)
    fail(Kind::Inconsistent,
         what + " has an empty size " + std::to_string(width) + "x" + std::to_string(height));
  if (width > static_cast<std::uint32_t>(std::max(limits.max_width, 0)) ||
      height > static_cast<std::uint32_t>(std::max(limits.max_height, 0)))
    fail(Kind::Oversized, what + " size " + std::to_string(width) + "x" + std::to_string(height) +
                              " exceeds " + std::to_string(limits.max_width) + "x" +
                              std::to_string(limits.max_height));
}

// A selection from the wire: sorted, unique, every id one of the scene's.
std::vector<ObjectId> decode_selection(const fb::Vector<std::uint32_t>* in, const Limits& limits) {
  std::vector<ObjectId> out;
  if (!in) return out;
  out.assign(in->begin(), in->end());
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (out[i] >= limits.object_count)
      fail(Kind::Inconsistent, "selected object " + std::to_string(out[i]) + " out of range (" +
                                   std::to_string(limits.object_count) + " objects)");
    if (i > 0 && out[i] <= out[i - 1])
      fail(Kind::Inconsistent, "selection not sorted or with duplicates at object " + std::to_string(out[i]));
  }
  return out;
}

}  // namespace detail

namespace {

Hello decode_hello(const wire::Hello& h, const Limits& limits) {
  // The version first: the rest may mean something else in another version.
  if (h.protocol_version() != kVersion)
    fail(Kind::WrongVersion, "peer speaks protocol version " + std::to_string(h.protocol_version()) +
                                 ", this node " + std::to_string(kVersion));
  if (h.scene_hash() != limits.scene_hash) {
    std::ostringstream s;
    s << std::hex << "peer's scene hash " << h.scene_hash() << " differs from this node's "
      << limits.scene_hash << ": the two nodes loaded different scenes";
    fail(Kind::WrongScene, s.str());
  }
  if (h.role() != wire::Role::Precompute && h.role() != wire::Role::Interact && h.role() != wire::Role::StateOwner)
    fail(Kind::Malformed, "hello with unknown role " + std::to_string(static_cast<int>(h.role())));
  Hello out;
  out.protocol_version = h.protocol_version();
  out.role = static_cast<Role>(h.role());
  out.scene_hash = h.scene_hash();
  if (h.name()) out.name = h.name()->str();
  return out;
}

// Every object's transform, finite, one per object of the receiver's scene.
std::vector<glm::mat4> decode_transforms(const fb::Vector<const wire::Mat4*>* in, const Limits& limits,
                                         const std::string& what) {
  const std::size_t count = in ? in->size() : 0;
  if (count != limits.object_count)
    fail(Kind::Inconsistent, what + " with " + std::to_string(count) + " transforms for " +
                                 std::to_string(limits.object_count) + " objects");
  std::vector<glm::mat4> out(count);
  for (std::size_t i = 0; i < count; ++i) {
    const fb::Array<float, 16>& m = *in->Get(static_cast<fb::uoffset_t>(i))->m();
    float* dst = &out[i][0][0];
    for (int k = 0; k < 16; ++k) {
      dst[k] = m[k];
      if (!std::isfinite(dst[k]))
        fail(Kind::Inconsistent, "transform of object " + std::to_string(i) + " is NaN or infinite");
    }
  }
  return out;
}

ViewStateMsg decode_view_state(const wire::ViewState& v, const Limits& limits) {
  ViewStateMsg out;
  out.version = v.version();
  if (v.depth() > static_cast<std::uint32_t>(kMaxDepth))
    fail(Kind::Inconsistent,
         "view state depth " + std::to_string(v.depth()) + " exceeds " + std::to_string(kMaxDepth));
  out.depth = static_cast<int>(v.depth());

  if (v.views()) {
    if (v.views()->size() > kMaxViews)
      fail(Kind::Oversized, "view state with " + std::to_string(v.views()->size()) + " views, at most " +
                                std::to_string(kMaxViews));
    for (const wire::View* view : *v.views()) {
      const std::string what = "view " + std::to_string(view->id());
      if (!view->camera()) fail(Kind::Malformed, what + " has no camera");
      View o;
      o.id = view->id();
      o.camera = from_wire(*view->camera());
      if (const std::string p = camera_problem(o.camera); !p.empty())
        fail(Kind::Inconsistent, what + "'s camera " + p);
      check_size(view->width(), view->height(), limits, what);
      o.width = static_cast<int>(view->width());
      o.height = static_cast<int>(view->height());
      if (view->end_tile_row() > static_cast<std::uint32_t>(tiles_along(o.height)) ||
          (view->end_tile_row() != 0 && view->first_tile_row() >= view->end_tile_row()) ||
          (view->end_tile_row() == 0 && view->first_tile_row() != 0))
        fail(Kind::Inconsistent, what + ": tile rows " + std::to_string(view->first_tile_row()) + ".." +
                                     std::to_string(view->end_tile_row()) + " are not a band of its " +
                                     std::to_string(tiles_along(o.height)) + " tile rows");
      o.rows = {static_cast<int>(view->first_tile_row()), static_cast<int>(view->end_tile_row())};
      for (const View& earlier : out.views)
        if (earlier.id == o.id)
          fail(Kind::Inconsistent, "view state names view " + std::to_string(o.id) + " twice");
      out.views.push_back(o);
    }
  }

  out.selection = decode_selection(v.selection(), limits);
  out.transforms = decode_transforms(v.transforms(), limits, "view state");
  out.held = v.held();
  out.navigation = v.navigation();
  return out;
}

RestMsg decode_rest(const wire::Rest& r, const Limits& limits) {
  return RestMsg{r.serial(), r.state_version(), decode_transforms(r.transforms(), limits, "rest"), r.samples()};
}

HintsMsg decode_hints(const wire::Hints& h, const Limits& limits) {
  HintsMsg out{h.serial(), h.state_version(), decode_transforms(h.transforms(), limits, "hints"), {}};
  if (h.serial() == 0) fail(Kind::Inconsistent, "hints of serial 0 (frames of the view state name 0)");
  if (h.candidates()) {
    if (h.candidates()->size() > kMaxCandidates)
      fail(Kind::Oversized, "hints with " + std::to_string(h.candidates()->size()) + " candidates, at most " +
                                std::to_string(kMaxCandidates));
    for (const wire::Candidate* c : *h.candidates()) {
      out.candidates.push_back(decode_selection(c->selection(), limits));
      if (out.candidates.back().empty()) fail(Kind::Inconsistent, "a hinted candidate selects nothing");
    }
  }
  return out;
}

}  // namespace

const char* kind_name(const Message& m) {
  static constexpr const char* kNames[] = {"hello", "view_state", "frame", "heartbeat", "credit",
                                           "stats", "error",      "rest",  "pass",  "hints",
                                           "ready", "swap"};
  static_assert(std::size(kNames) == std::variant_size_v<Message>);
  return kNames[m.index()];
}

const char* kind_name(DecodeError::Kind kind) {
  switch (kind) {
    case Kind::Malformed:
      return "malformed";
    case Kind::Oversized:
      return "oversized";
    case Kind::WrongVersion:
      return "wrong_version";
    case Kind::WrongScene:
      return "wrong_scene";
    case Kind::Inconsistent:
      return "inconsistent";
  }
  return "unknown";
}

ErrorCode error_code(DecodeError::Kind kind) {
  switch (kind) {
    case Kind::Malformed:
    case Kind::Oversized:
      return ErrorCode::Malformed;
    case Kind::WrongVersion:
      return ErrorCode::WrongVersion;
    case Kind::WrongScene:
      return ErrorCode::WrongScene;
    case Kind::Inconsistent:
      return ErrorCode::Inconsistent;
  }
  return ErrorCode::Other;
}

std::vector<std::uint8_t> encode(const Hello& m) {
  fb::FlatBufferBuilder b(128 + m.name.size());
  const auto body = wire::CreateHelloDirect(b, m.protocol_version, static_cast<wire::Role>(m.role),
                                            m.scene_hash, m.name.c_str());
  return finish(b, wire::Body::Hello, body);
}

std::vector<std::uint8_t> encode(const ViewStateMsg& m) {
  fb::FlatBufferBuilder b(256 + m.views.size() * 96 + m.selection.size() * 4 + m.transforms.size() * 64);
  std::vector<fb::Offset<wire::View>> views;
  for (const View& v : m.views) {
    const wire::Camera camera = to_wire(v.camera);
    views.push_back(
        wire::CreateView(b, v.id, &camera, to_uint(v.width, "view width"), to_uint(v.height, "view height"),
                         to_uint(v.rows.first, "first tile row"), to_uint(v.rows.end, "end tile row")));
  }
  const std::vector<wire::Mat4> transforms = to_wire(m.transforms);
  const auto body =
      wire::CreateViewStateDirect(b, m.version, &views, &m.selection, &transforms, to_uint(m.depth, "depth"), m.held,
                                  m.navigation);
  return finish(b, wire::Body::ViewState, body);
}

std::vector<std::uint8_t> encode(const Heartbeat& m) {
  fb::FlatBufferBuilder b(64);
  return finish(b, wire::Body::Heartbeat, wire::CreateHeartbeat(b, m.seq, m.sent_ns));
}

std::vector<std::uint8_t> encode(const Credit& m) {
  fb::FlatBufferBuilder b(64);
  return finish(b, wire::Body::Credit, wire::CreateCredit(b, m.frames));
}

std::vector<std::uint8_t> encode(const Stats& m) {
  fb::FlatBufferBuilder b(160);
  const auto body =
      wire::CreateStats(b, m.sent_ns, m.received, m.dropped_invalid, m.frames_sent, m.frames_skipped,
                        m.frames_received, m.bytes_sent, m.bytes_received, m.precomputes, m.last_compute_ms);
  return finish(b, wire::Body::Stats, body);
}

std::vector<std::uint8_t> encode(const ErrorMsg& m) {
  fb::FlatBufferBuilder b(64 + m.message.size());
  return finish(b, wire::Body::Error, wire::CreateErrorDirect(b, m.code, m.message.c_str()));
}

std::vector<std::uint8_t> encode(const RestMsg& m) {
  fb::FlatBufferBuilder b(128 + m.transforms.size() * 64);
  const std::vector<wire::Mat4> transforms = to_wire(m.transforms);
  return finish(b, wire::Body::Rest, wire::CreateRestDirect(b, m.serial, m.state_version, &transforms, m.samples));
}

std::vector<std::uint8_t> encode(const HintsMsg& m) {
  std::size_t ids = 0;
  for (const auto& c : m.candidates) ids += c.size();
  fb::FlatBufferBuilder b(128 + m.transforms.size() * 64 + m.candidates.size() * 16 + ids * 4);
  const std::vector<wire::Mat4> transforms = to_wire(m.transforms);
  std::vector<fb::Offset<wire::Candidate>> candidates;
  for (const auto& c : m.candidates) candidates.push_back(wire::CreateCandidateDirect(b, &c));
  return finish(b, wire::Body::Hints,
                wire::CreateHintsDirect(b, m.serial, m.state_version, &transforms, &candidates));
}

std::vector<std::uint8_t> encode(const ReadyMsg& m) {
  fb::FlatBufferBuilder b(64);
  return finish(b, wire::Body::Ready, wire::CreateReady(b, m.view, m.version, m.shown_version, m.shown_ns));
}

std::vector<std::uint8_t> encode(const SwapMsg& m) {
  fb::FlatBufferBuilder b(48);
  return finish(b, wire::Body::Swap, wire::CreateSwap(b, m.version));
}

Message decode(std::span<const std::uint8_t> bytes, const Limits& limits, std::shared_ptr<const void> keep_alive,
               std::shared_ptr<GBufferLayers> recycle) {
  if (bytes.size() > limits.max_message_bytes || bytes.size() >= FLATBUFFERS_MAX_BUFFER_SIZE)
    fail(Kind::Oversized, "message of " + std::to_string(bytes.size()) + " bytes exceeds the limit of " +
                              std::to_string(std::min<std::size_t>(limits.max_message_bytes,
                                                                   FLATBUFFERS_MAX_BUFFER_SIZE - 1)));
  // Flatbuffers reads its scalars in place: bytes that a transport left misaligned are
  // read from an aligned copy (which then also backs the frame's layers).
  if (reinterpret_cast<std::uintptr_t>(bytes.data()) % alignof(std::max_align_t) != 0) {
    auto copy = std::make_shared<std::vector<std::max_align_t>>(
        (bytes.size() + sizeof(std::max_align_t) - 1) / sizeof(std::max_align_t));
    if (!bytes.empty()) std::memcpy(copy->data(), bytes.data(), bytes.size());
    bytes = {reinterpret_cast<const std::uint8_t*>(copy->data()), bytes.size()};
    keep_alive = std::move(copy);
  }
  fb::Verifier::Options options;
  options.max_depth = 16;
  options.max_tables = 1024;
  fb::Verifier verifier(bytes.data(), bytes.size(), options);
  if (!wire::VerifyMessageBuffer(verifier))
    fail(Kind::Malformed, "not a valid splitray message (" + std::to_string(bytes.size()) + " bytes)");
  const wire::Message* m = wire::GetMessage(bytes.data());
  switch (m->body_type()) {
    case wire::Body::Hello:
      if (const auto* h = m->body_as_Hello()) return decode_hello(*h, limits);
      break;
    case wire::Body::ViewState:
      if (const auto* v = m->body_as_ViewState()) return decode_view_state(*v, limits);
      break;
    case wire::Body::Frame:
      if (const auto* f = m->body_as_Frame())
        return decode_frame(*f, limits, std::move(keep_alive), std::move(recycle));
      break;
    case wire::Body::Heartbeat:
      if (const auto* h = m->body_as_Heartbeat()) return Heartbeat{h->seq(), h->sent_ns()};
      break;
    case wire::Body::Credit:
      if (const auto* c = m->body_as_Credit()) return Credit{c->frames()};
      break;
    case wire::Body::Stats:
      if (const auto* s = m->body_as_Stats())
        return Stats{s->sent_ns(),        s->received(),        s->dropped_invalid(), s->frames_sent(),
                     s->frames_skipped(), s->frames_received(), s->bytes_sent(),      s->bytes_received(),
                     s->precomputes(),    s->last_compute_ms()};
      break;
    case wire::Body::Rest:
      if (const auto* r = m->body_as_Rest()) return decode_rest(*r, limits);
      break;
    case wire::Body::Pass:
      if (const auto* p = m->body_as_Pass()) return decode_pass(*p, limits);
      break;
    case wire::Body::Hints:
      if (const auto* h = m->body_as_Hints()) return decode_hints(*h, limits);
      break;
    case wire::Body::Ready:
      if (const auto* r = m->body_as_Ready()) return ReadyMsg{r->view(), r->version(), r->shown_version(), r->shown_ns()};
      break;
    case wire::Body::Swap:
      if (const auto* s = m->body_as_Swap()) return SwapMsg{s->version()};
      break;
    case wire::Body::Error:
      if (const auto* e = m->body_as_Error())
        return ErrorMsg{e->code(), e->message() ? e->message()->str() : ""};
      break;
    default:
      fail(Kind::Malformed, "message of unknown type " + std::to_string(static_cast<int>(m->body_type())));
  }
  fail(Kind::Malformed,
       std::string("message of type ") + wire::EnumNameBody(m->body_type()) + " without its body");
}

Limits limits_for(const SceneDesc& scene) {
  Limits l;
  l.object_count = scene.objects.size();
  l.light_count = static_cast<int>(scene.lights.size());
  l.scene_hash = scene_hash(scene);
  return l;
}

}  // namespace splitray::protocol
