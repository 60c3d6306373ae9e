// The wire protocol: every message round-trips; a G-buffer survives encoding with each
// compression well enough that the split path renders the same image from it; and no
// input, however broken, does anything but decode or throw DecodeError.
#include <chrono>
#include <cstring>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <type_traits>

#include <flatbuffers/flatbuffers.h>
#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>
#include <lz4.h>
#include <zstd.h>

#include "protocol/messages.h"
#include "core/precompute.h"
#include "core/scene_builders.h"
#include "core/split_update.h"
#include "core/tracer.h"

namespace splitray::protocol {
namespace {

using Kind = DecodeError::Kind;
using Bytes = std::vector<std::uint8_t>;

Limits limits_for(const Scene& scene) { return protocol::limits_for(scene.desc()); }

// Decodes `bytes`, expecting a DecodeError of `kind`; returns its message.
std::string expect_refused(const Bytes& bytes, const Limits& limits, Kind kind) {
  try {
    decode(bytes, limits);
  } catch (const DecodeError& e) {
    EXPECT_EQ(kind_name(e.kind()), std::string(kind_name(kind))) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    return e.what();
  }
  ADD_FAILURE() << "decoded although it should be " << kind_name(kind);
  return {};
}

template <class T>
T round_trip(const T& m, const Limits& limits = {}) {
  const Message out = decode(encode(m), limits);
  EXPECT_TRUE(std::holds_alternative<T>(out)) << kind_name(out);
  return std::get<T>(out);
}

ViewStateMsg sample_view_state(const Scene& scene) {
  ViewStateMsg v;
  v.version = 42;
  v.views.push_back({7, scene.camera(), 640, 360});
  v.views.push_back({9, {{1, 2, 3}, {0, 1, 0}, {0, 1, 0.5f}, 30.0f}, 16384, 1});
  v.selection = scene.desc().resolve("door");
  for (ObjectId id = 0; id < scene.object_count(); ++id) v.transforms.push_back(scene.transform(id));
  v.transforms.back() = glm::translate(glm::mat4(1.0f), {0.5f, -1.0f, 2.0f}) * v.transforms.back();
  v.depth = 3;
  return v;
}

TEST(ProtocolMessages, RoundTripEveryKind) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);

  const Hello hello{kVersion, Role::Interact, limits.scene_hash, "interact@host"};
  EXPECT_EQ(round_trip(hello, limits), hello);
  const Hello anonymous{kVersion, Role::Precompute, limits.scene_hash, ""};
  EXPECT_EQ(round_trip(anonymous, limits), anonymous);

  const ViewStateMsg view = sample_view_state(scene);
  EXPECT_EQ(round_trip(view, limits), view);
  ViewStateMsg bare = view;
  bare.views.clear();
  bare.selection.clear();
  bare.depth = 0;
  EXPECT_EQ(round_trip(bare, limits), bare);
  ViewStateMsg held = view;
  held.held = true;
  EXPECT_EQ(round_trip(held, limits), held);

  const Heartbeat beat{~0ull, 123456789012345ull};
  EXPECT_EQ(round_trip(beat), beat);
  const Credit credit{3};
  EXPECT_EQ(round_trip(credit), credit);
  const Stats stats{1, 2, 3, 4, 5, 6, 7, 8, 9, 10.5f};
  EXPECT_EQ(round_trip(stats), stats);
  const ErrorMsg error{static_cast<std::uint32_t>(ErrorCode::WrongScene), "scene hash differs"};
  EXPECT_EQ(round_trip(error), error);
  EXPECT_EQ(round_trip(ErrorMsg{}), ErrorMsg{});
  const ReadyMsg ready{5, 17, 16, 1797582410363534728ull};
  EXPECT_EQ(round_trip(ready), ready);
  EXPECT_EQ(round_trip(SwapMsg{~0ull}), SwapMsg{~0ull});
  EXPECT_STREQ(kind_name(Message{ready}), "ready");
  EXPECT_STREQ(kind_name(Message{SwapMsg{}}), "swap");

  EXPECT_STREQ(kind_name(Message{hello}), "hello");
  EXPECT_STREQ(kind_name(Message{view}), "view_state");
  EXPECT_STREQ(kind_name(Message{FrameMsg{}}), "frame");
  EXPECT_STREQ(kind_name(Message{error}), "error");
  EXPECT_STREQ(kind_name(Kind::WrongScene), "wrong_scene");
  EXPECT_EQ(error_code(Kind::WrongVersion), ErrorCode::WrongVersion);
}

TEST(ProtocolMessages, SceneHashCoversContentNotPose) {
  const SceneDesc a = demo_scene();
  const std::uint64_t h = scene_hash(a);
  EXPECT_EQ(scene_hash(demo_scene()), h);
  SceneDesc moved = a;
  moved.objects[1].transform = glm::translate(glm::mat4(1.0f), {1, 2, 3});
  moved.camera.eye += glm::vec3(1.0f);
  EXPECT_EQ(scene_hash(moved), h);
  SceneDesc other = a;
  other.materials[0].diffuse.x += 0.01f;
  EXPECT_NE(scene_hash(other), h);
  other = a;
  other.objects[0].name += "x";
  EXPECT_NE(scene_hash(other), h);
  other = a;
  other.objects[2].mesh.positions[0].y += 1e-3f;
  EXPECT_NE(scene_hash(other), h);
  other = a;
  other.lights[1].intensity *= 2.0f;
  EXPECT_NE(scene_hash(other), h);
  EXPECT_NE(scene_hash(stress_scene()), h);
  // Only what a light's type uses: a point light's direction, a directional light's
  // position, are not hashed (protocol/README.md, "The scene hash").
  for (std::size_t l = 0; l < a.lights.size(); ++l) {
    other = a;
    const bool point = a.lights[l].type == Light::Type::Point;
    (point ? other.lights[l].direction : other.lights[l].position) += glm::vec3(0.5f);
    EXPECT_EQ(scene_hash(other), h) << l;
    (point ? other.lights[l].position : other.lights[l].direction) += glm::vec3(0.5f);
    EXPECT_NE(scene_hash(other), h) << l;
  }
}

TEST(ProtocolMessages, RefusesWrongHelloAndBadViewStates) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  expect_refused(encode(Hello{kVersion + 1, Role::Interact, limits.scene_hash, "future"}), limits,
                 Kind::WrongVersion);
  const std::string why = expect_refused(
      encode(Hello{kVersion, Role::Interact, limits.scene_hash ^ 1, "other"}), limits, Kind::WrongScene);
  EXPECT_NE(why.find("scene"), std::string::npos) << why;

  Limits tiny = limits;
  tiny.max_message_bytes = 16;
  expect_refused(encode(Hello{kVersion, Role::Interact, limits.scene_hash, "hello"}), tiny, Kind::Oversized);

  const ViewStateMsg good = sample_view_state(scene);
  auto refused = [&](auto&& change, Kind kind) {
    ViewStateMsg v = good;
    change(v);
    return expect_refused(encode(v), limits, kind);
  };
  refused([](ViewStateMsg& v) { v.selection.push_back(99); }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { std::swap(v.selection[0], v.selection[1]); }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.selection.push_back(v.selection.back()); }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.transforms.pop_back(); }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.transforms[2][3][1] = std::numeric_limits<float>::quiet_NaN(); },
          Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.depth = kMaxDepth + 1; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[0].width = 16385; }, Kind::Oversized);
  refused([](ViewStateMsg& v) { v.views[0].height = 0; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[1].id = v.views[0].id; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[0].camera.fov_deg = 180.0f; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[0].camera.target = v.views[0].camera.eye; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[0].camera.up = v.views[0].camera.target - v.views[0].camera.eye; },
          Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views.resize(kMaxViews + 1, v.views[0]); }, Kind::Oversized);
  // A band of tile rows: inside the view's, not empty; both 0 is the whole view.
  const int rows = tiles_along(good.views[0].height);
  refused([&](ViewStateMsg& v) { v.views[0].rows = {0, rows + 1}; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[0].rows = {2, 2}; }, Kind::Inconsistent);
  refused([](ViewStateMsg& v) { v.views[0].rows = {1, 0}; }, Kind::Inconsistent);
  ViewStateMsg band = good;
  band.views[0].rows = {1, rows};
  EXPECT_EQ(std::get<ViewStateMsg>(decode(encode(band), limits)), band);
}

// ---- Frames ----

// protocol/README.md describes the layers for other languages; it must say what the code
// sends: the same layers, in the table's order, of the same encoding and multiplicity.
TEST(ProtocolDoc, TheReadmesLayerTableIsTheCodes) {
  std::ifstream in(std::string(SPLITRAY_SOURCE_DIR) + "/protocol/README.md");
  ASSERT_TRUE(in);
  std::string line;
  while (std::getline(in, line) && line.find("<!-- layers:") == std::string::npos) {
  }
  ASSERT_TRUE(in) << "the README lacks its layer table";
  std::getline(in, line);  // header
  std::getline(in, line);  // rule
  auto cells = [](const std::string& row) {
    std::vector<std::string> out;
    std::stringstream ss(row);
    std::string cell;
    std::getline(ss, cell, '|');
    while (std::getline(ss, cell, '|')) {
      const auto b = cell.find_first_not_of(" `"), e = cell.find_last_not_of(" `");
      out.push_back(b == std::string::npos ? "" : cell.substr(b, e - b + 1));
    }
    return out;
  };
  auto encoding = [](Element e) -> std::string {
    switch (e) {
      case Element::F32:
      case Element::Beam:
        return "F32";
      case Element::F32x3:
        return "F32x3";
      case Element::U8:
        return "U8";
      case Element::U16:
        return "U16";
      case Element::U32:
        return "U32";
    }
    return "?";
  };
  auto elements = [](Per per) -> std::string {
    switch (per) {
      case Per::Pixel:
        return "P";
      case Per::TileEdge:
        return "T + 1";
      case Per::Node:
        return "N";
      case Per::SecondaryNode:
        return "N - P";
      case Per::TileBeam:
        return "19 T (1 + L)";
    }
    return "?";
  };
  int row = 0;
  while (std::getline(in, line) && line.rfind("|", 0) == 0) {
    const std::vector<std::string> c = cells(line);
    ASSERT_LT(row, kLayerCount) << line;
    ASSERT_GE(c.size(), 3u) << line;
    const LayerInfo& want = kGBufferLayers[row];
    EXPECT_EQ(c[0], want.name);
    EXPECT_EQ(c[1], encoding(want.element)) << want.name;
    EXPECT_EQ(c[2], elements(want.per)) << want.name;
    ++row;
  }
  EXPECT_EQ(row, kLayerCount);
}


void expect_same_layers(const GBuffer& a, const GBuffer& b) {
  auto same = [](auto x, auto y) {
    return x.size() == y.size() && (x.empty() || std::memcmp(x.data(), y.data(), x.size_bytes()) == 0);
  };
  for (int i = 0; i < kLayerCount; ++i) EXPECT_TRUE(same(a.layer_bytes(i), b.layer_bytes(i))) << kGBufferLayers[i].name;
  EXPECT_EQ(a.light_count, b.light_count);
  EXPECT_EQ(a.tiles_x, b.tiles_x);
  EXPECT_EQ(a.tiles_y, b.tiles_y);
  EXPECT_EQ(a.state.camera, b.state.camera);
  EXPECT_EQ(a.state.width, b.state.width);
  EXPECT_EQ(a.state.height, b.state.height);
  EXPECT_EQ(a.state.depth, b.state.depth);
}

bool points_into(const void* p, const Bytes& buffer) {
  const auto* b = static_cast<const std::uint8_t*>(p);
  return b >= buffer.data() && b < buffer.data() + buffer.size();
}

class ProtocolFrame : public ::testing::TestWithParam<std::tuple<int, Compression>> {};

TEST_P(ProtocolFrame, RoundTripRendersTheSameImage) {
  const auto [depth, compression] = GetParam();
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  const std::vector<ObjectId> door = scene.desc().resolve("door");
  const auto original = precompute(scene, scene.camera(), 64, 36, depth, door);

  const auto bytes =
      std::make_shared<const Bytes>(encode_frame(*original, 17, 3, compression, 12.5f, 987654321));
  for (const bool in_place : {true, false}) {
    const Message m = decode(*bytes, limits, in_place ? bytes : nullptr);
    ASSERT_TRUE(std::holds_alternative<FrameMsg>(m)) << kind_name(m);
    const FrameMsg& f = std::get<FrameMsg>(m);
    EXPECT_EQ(f.state_version, 17u);
    EXPECT_EQ(f.view_id, 3u);
    EXPECT_EQ(f.compute_ms, 12.5f);
    EXPECT_EQ(f.sent_ns, 987654321u);
    ASSERT_TRUE(f.gbuffer);
    expect_same_layers(*original, *f.gbuffer);
    EXPECT_TRUE(f.gbuffer->state.selection.empty());
    EXPECT_TRUE(f.gbuffer->state.transforms.empty());
    if (compression == Compression::None) {
      // Read in place when the message's memory is kept alive, copied when it is not.
      EXPECT_EQ(points_into(f.gbuffer->object.data(), *bytes), in_place);
      EXPECT_EQ(f.gbuffer->external != nullptr, in_place);
    } else {
      EXPECT_FALSE(points_into(f.gbuffer->object.data(), *bytes));
      EXPECT_TRUE(f.gbuffer->layers);
    }
  }

  // Bytes that a transport left misaligned decode the same.
  Bytes shifted(bytes->size() + 1);
  std::memcpy(shifted.data() + 1, bytes->data(), bytes->size());
  const Message m = decode(std::span(shifted).subspan(1), limits);
  ASSERT_TRUE(std::holds_alternative<FrameMsg>(m));
  expect_same_layers(*original, *std::get<FrameMsg>(m).gbuffer);

  // The receiver completes the state from the ViewState it sent.
  auto received = std::make_shared<GBuffer>(*std::get<FrameMsg>(decode(*bytes, limits, bytes)).gbuffer);
  received->state.selection = original->state.selection;
  received->state.transforms = original->state.transforms;
  SplitFrame want(scene, original), got(scene, received);
  const glm::mat4 move = glm::translate(glm::mat4(1.0f), {0.15f, 0.05f, 0.3f});
  for (ObjectId id : door) scene.set_transform(id, move * scene.transform(id));
  const UpdateStats want_stats = want.update(), got_stats = got.update();
  EXPECT_GT(want_stats.o_pixels + want_stats.updated_pixels, 0u);
  EXPECT_EQ(max_abs_diff(want.image(), got.image()), 0.0f);
  EXPECT_EQ(want_stats.updated_pixels, got_stats.updated_pixels);
}

std::string param_name(const ::testing::TestParamInfo<std::tuple<int, Compression>>& info) {
  static const char* names[] = {"None", "Lz4", "Zstd"};
  return "Depth" + std::to_string(std::get<0>(info.param)) + names[static_cast<int>(std::get<1>(info.param))];
}

INSTANTIATE_TEST_SUITE_P(Protocol, ProtocolFrame,
                         ::testing::Combine(::testing::Values(1, 2),
                                            ::testing::Values(Compression::None, Compression::Lz4,
                                                              Compression::Zstd)),
                         param_name);

// Encoding into a slot gives the bytes encode_frame gives, at the slot's start.
TEST(ProtocolFrame, EncodeIntoASlotGivesTheSameBytes) {
  Scene scene(demo_scene());
  for (int depth : {0, 1, 5}) {
    const auto g = precompute(scene, scene.camera(), 37, 21, depth, scene.desc().resolve("glass_ball"));
    for (Compression c : {Compression::None, Compression::Lz4}) {
      const Bytes want = encode_frame(*g, 9, 2, c, 1.5f, 77);
      Bytes slot(want.size() + 100, 0xAB);
      std::size_t asked = 0;
      const std::size_t size = encode_frame_into(*g, 9, 2, c, 1.5f, 77, [&](std::size_t n) {
        asked = n;
        return std::span<std::uint8_t>(slot);
      });
      EXPECT_EQ(size, want.size());
      EXPECT_EQ(asked, want.size());
      EXPECT_TRUE(std::equal(want.begin(), want.end(), slot.begin())) << "depth " << depth;
      EXPECT_EQ(slot[want.size()], 0xAB);  // nothing past the message
      Bytes small(want.size() - 1);
      EXPECT_THROW(encode_frame_into(*g, 9, 2, c, 1.5f, 77, [&](std::size_t) { return std::span<std::uint8_t>(small); }),
                   Error);
    }
  }
}

// A stream of compressed frames decodes into the memory of the frame let go before.
TEST(ProtocolFrame, DecodeRecyclesTheLayersItIsGiven) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  const auto g = precompute(scene, scene.camera(), 48, 32, 3, scene.desc().resolve("glass_ball"));
  const Bytes bytes = encode_frame(*g, 1, 0, Compression::Zstd, 0.0f, 0);
  const auto pool = std::make_shared<GBufferLayers>();
  const std::uint16_t* first = nullptr;
  for (int i = 0; i < 2; ++i) {
    const Message m = decode(bytes, limits, {}, pool);
    const GBuffer& got = *std::get<FrameMsg>(m).gbuffer;
    EXPECT_EQ(got.layers, pool);
    expect_same_layers(*g, got);
    if (i == 0) first = got.object.data();
    EXPECT_EQ(got.object.data(), first);  // the same memory, not fresh pages
  }
  EXPECT_EQ(pool.use_count(), 1);
}

// Not a speed test: reports what a 720p frame costs on the wire.
TEST(ProtocolFrameSize, BytesPerPixel720p) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  const auto g = precompute(scene, scene.camera(), 1280, 720, 1, scene.desc().resolve("door"));
  const double pixels = 1280.0 * 720.0;
  for (const auto& [compression, name] :
       {std::pair{Compression::None, "none"}, std::pair{Compression::Lz4, "lz4"},
        std::pair{Compression::Zstd, "zstd"}}) {
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    const auto bytes = std::make_shared<const Bytes>(encode_frame(*g, 1, 0, compression, 0.0f, 0));
    const auto t1 = Clock::now();
    const Message m = decode(*bytes, limits, bytes);
    const auto t2 = Clock::now();
    ASSERT_TRUE(std::holds_alternative<FrameMsg>(m));
    auto ms = [](auto d) { return std::chrono::duration<double, std::milli>(d).count(); };
    std::printf(
        "[ protocol ] 1280x720 depth 1, %-4s: %6.2f bytes/pixel (%.1f MB), encode %.1f ms, decode %.1f ms\n",
        name, static_cast<double>(bytes->size()) / pixels, static_cast<double>(bytes->size()) / 1e6,
        ms(t1 - t0), ms(t2 - t1));
  }
}

// ---- Frames written by hand, as another implementation would write them ----

// The schema's field slots (vtable offsets 4 + 2 * field id), written out here on purpose:
// this builder checks protocol/README.md's layout against the decoder.
struct RawLayer {
  std::string name;
  std::uint8_t encoding = 0;     // F32, U16, U32, F32x3
  std::uint8_t compression = 0;  // None, Lz4, Zstd
  std::uint64_t raw_bytes = 0;
  Bytes data;
  std::uint8_t shuffle = 0;      // lanes the bytes were transposed in before compression
};

struct RawFrame {
  std::uint64_t state_version = 0;
  std::uint32_t view_id = 0;
  Camera camera;
  std::uint32_t width = 0, height = 0, depth = 0, nodes = 0, light_count = 0;
  float compute_ms = 0.0f;
  std::uint64_t sent_ns = 0;
  std::vector<RawLayer> layers;

  RawLayer& layer(const std::string& name) {
    for (RawLayer& l : layers)
      if (l.name == name) return l;
    throw Error("no layer " + name);
  }
};

flatbuffers::voffset_t slot(int field_id) {
  return static_cast<flatbuffers::voffset_t>(4 + 2 * field_id);
}

Bytes write_raw(const RawFrame& f) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<flatbuffers::Offset<void>> layers;
  for (const RawLayer& l : f.layers) {
    const auto name = b.CreateString(l.name);
    b.ForceVectorAlignment(l.data.size(), 1, 16);
    const auto data = b.CreateVector(l.data);
    const auto start = b.StartTable();
    b.AddOffset(slot(0), name);
    b.AddElement<std::uint8_t>(slot(1), l.encoding, 0);
    b.AddElement<std::uint8_t>(slot(2), l.compression, 0);
    b.AddElement<std::uint64_t>(slot(3), l.raw_bytes, 0);
    b.AddOffset(slot(4), data);
    b.AddElement<std::uint8_t>(slot(5), l.shuffle, 0);
    layers.push_back(flatbuffers::Offset<void>(b.EndTable(start)));
  }
  const auto layer_vector = b.CreateVector(layers);
  // The schema's Camera struct: a bool padded to 4 bytes between the pinhole and the screen.
  struct WireCamera {
    float eye[3], target[3], up[3], fov_deg;
    std::uint8_t off_axis, padding[3];
    float screen[9];
  };
  static_assert(sizeof(WireCamera) == 80);
  const Camera& c = f.camera;
  const WireCamera camera{{c.eye.x, c.eye.y, c.eye.z},
                          {c.target.x, c.target.y, c.target.z},
                          {c.up.x, c.up.y, c.up.z},
                          c.fov_deg,
                          0,
                          {},
                          {}};
  auto start = b.StartTable();
  b.AddElement<std::uint64_t>(slot(0), f.state_version, 0);
  b.AddElement<std::uint32_t>(slot(1), f.view_id, 0);
  b.AddStruct(slot(2), &camera);
  b.AddElement<std::uint32_t>(slot(3), f.width, 0);
  b.AddElement<std::uint32_t>(slot(4), f.height, 0);
  b.AddElement<std::uint32_t>(slot(5), f.depth, 0);
  b.AddElement<std::uint32_t>(slot(6), f.nodes, 0);
  b.AddElement<std::uint32_t>(slot(7), f.light_count, 0);
  b.AddElement<float>(slot(8), f.compute_ms, 0.0f);
  b.AddElement<std::uint64_t>(slot(9), f.sent_ns, 0);
  b.AddOffset(slot(10), layer_vector);
  const flatbuffers::Offset<void> frame(b.EndTable(start));
  start = b.StartTable();
  b.AddElement<std::uint8_t>(slot(0), 3, 0);  // body_type: Frame
  b.AddOffset(slot(1), frame);
  b.Finish(flatbuffers::Offset<void>(b.EndTable(start)), "SRAY");
  return {b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize()};
}

template <class T>
RawLayer raw_layer(const std::string& name, std::uint8_t encoding, std::span<const T> s) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(s.data());
  return {name, encoding, 0, s.size_bytes(), Bytes(p, p + s.size_bytes())};
}

void put(std::vector<float>& out, const Bounds& b) {
  out.insert(out.end(), {b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z});
}

// The G-buffer as the README lays it out, uncompressed.
RawFrame raw_frame(const GBuffer& g, std::uint32_t light_count) {
  RawFrame f;
  f.state_version = 5;
  f.camera = g.state.camera;
  f.width = static_cast<std::uint32_t>(g.width());
  f.height = static_cast<std::uint32_t>(g.height());
  f.depth = static_cast<std::uint32_t>(g.state.depth);
  f.nodes = static_cast<std::uint32_t>(g.nodes());
  f.light_count = light_count;
  f.layers.push_back(raw_layer("radiance", 3, g.radiance));
  f.layers.push_back(raw_layer("primary_t", 0, g.primary_t));
  f.layers.push_back(raw_layer("tile_start", 2, g.tile_start));
  f.layers.push_back(raw_layer("object", 1, g.object));
  f.layers.push_back(raw_layer("visible", 1, g.visible));
  f.layers.push_back(raw_layer("children", 4, g.children));
  f.layers.push_back(raw_layer("dir_oct", 2, g.dir_oct));
  f.layers.push_back(raw_layer("t_half", 1, g.t_half));
  // Per tile: the secondary beam, then one per light; each 19 floats.
  std::vector<float> tiles;
  auto beam = [&](const Beam& b) {
    put(tiles, b.origin);
    put(tiles, b.dir);
    put(tiles, b.box);
    tiles.push_back(b.tmax);
  };
  for (const Beam& b : g.tile_beams) beam(b);
  f.layers.push_back(raw_layer("tiles", 0, std::span<const float>(tiles)));
  return f;
}

class ProtocolRaw : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_ = std::make_unique<Scene>(demo_scene());
    limits_ = limits_for(*scene_);
    g_ = precompute(*scene_, scene_->camera(), 40, 24, 2, scene_->desc().resolve("door"));
    good_ = raw_frame(*g_, static_cast<std::uint32_t>(limits_.light_count));
  }
  std::string refused(const std::function<void(RawFrame&)>& change, Kind kind) {
    RawFrame f = good_;
    change(f);
    return expect_refused(write_raw(f), limits_, kind);
  }

  std::unique_ptr<Scene> scene_;
  Limits limits_;
  std::shared_ptr<GBuffer> g_;
  RawFrame good_;
};

TEST_F(ProtocolRaw, HandWrittenFrameDecodes) {
  const Message m = decode(write_raw(good_), limits_);
  ASSERT_TRUE(std::holds_alternative<FrameMsg>(m));
  expect_same_layers(*g_, *std::get<FrameMsg>(m).gbuffer);
  // Layers may come in any order.
  RawFrame shuffled = good_;
  std::reverse(shuffled.layers.begin(), shuffled.layers.end());
  expect_same_layers(*g_, *std::get<FrameMsg>(decode(write_raw(shuffled), limits_)).gbuffer);
}

// A layer compressed after its bytes were transposed in lanes of its scalars' width (the
// spec's "shuffle", written here by hand) decodes to the same layer; other lanes, and a
// shuffle on uncompressed data, are refused.
TEST_F(ProtocolRaw, ShuffledLayersDecodeAndOtherLanesAreRefused) {
  auto shuffled = [](std::uint8_t lanes, std::uint8_t encoded_as) {
    return [=](RawFrame& f) {
      RawLayer& l = f.layer("primary_t");
      const std::size_t m = l.data.size() / lanes;
      Bytes t(l.data.size());
      for (std::size_t i = 0; i < m; ++i)
        for (std::size_t j = 0; j < lanes; ++j) t[j * m + i] = l.data[i * lanes + j];
      Bytes packed(static_cast<std::size_t>(LZ4_compressBound(static_cast<int>(t.size()))));
      const int size = LZ4_compress_default(reinterpret_cast<const char*>(t.data()), reinterpret_cast<char*>(packed.data()),
                                            static_cast<int>(t.size()), static_cast<int>(packed.size()));
      ASSERT_GT(size, 0);
      packed.resize(static_cast<std::size_t>(size));
      l.data = packed;
      l.compression = 1;  // Lz4
      l.shuffle = encoded_as;
    };
  };
  RawFrame f = good_;
  shuffled(4, 4)(f);
  const Message m = decode(write_raw(f), limits_);
  ASSERT_TRUE(std::holds_alternative<FrameMsg>(m));
  expect_same_layers(*g_, *std::get<FrameMsg>(m).gbuffer);
  // The encoder's own (it shuffles every compressed layer wider than bytes) come back the same.
  for (const Compression c : {Compression::Lz4, Compression::Zstd})
    expect_same_layers(*g_, *std::get<FrameMsg>(decode(encode_frame(*g_, 1, 0, c, 0.0f, 0), limits_)).gbuffer);
  std::string why = refused(shuffled(4, 2), Kind::Inconsistent);
  EXPECT_NE(why.find("shuffled in lanes of 2"), std::string::npos) << why;
  refused([](RawFrame& f) { f.layer("primary_t").shuffle = 4; }, Kind::Inconsistent);  // uncompressed
  refused([](RawFrame& f) { f.layer("children").shuffle = 1; }, Kind::Inconsistent);
}

TEST_F(ProtocolRaw, RefusesInconsistentFrames) {
  std::string why = refused([](RawFrame& f) { f.layer("primary_t").raw_bytes += 4; }, Kind::Inconsistent);
  EXPECT_NE(why.find("primary_t"), std::string::npos) << why;
  refused([](RawFrame& f) { f.layer("t_half").data.pop_back(); }, Kind::Inconsistent);
  refused(
      [](RawFrame& f) {
        RawLayer& l = f.layer("tiles");
        l.data.resize(l.data.size() - 4);
        l.raw_bytes = l.data.size();
      },
      Kind::Inconsistent);
  why = refused([](RawFrame& f) { f.layers.erase(f.layers.begin() + 4); }, Kind::Inconsistent);
  EXPECT_NE(why.find("visible"), std::string::npos) << why;
  refused([](RawFrame& f) { f.layers.push_back(f.layers[1]); }, Kind::Inconsistent);
  refused([](RawFrame& f) { f.layers.push_back({"extra", 0, 0, 0, {}}); }, Kind::Inconsistent);
  refused([](RawFrame& f) { f.layer("object").encoding = 2; }, Kind::Inconsistent);
  refused([](RawFrame& f) { f.layer("object").compression = 9; }, Kind::Malformed);
  refused([](RawFrame& f) { f.nodes += 2; }, Kind::Inconsistent);
  refused([](RawFrame& f) { f.nodes = 5; }, Kind::Inconsistent);  // fewer nodes than pixels
  refused([](RawFrame& f) { f.depth = kMaxDepth + 1; }, Kind::Inconsistent);
  why = refused([](RawFrame& f) { f.depth = 1; }, Kind::Inconsistent);  // children below the depth limit
  EXPECT_NE(why.find("depth limit"), std::string::npos) << why;
  refused([](RawFrame& f) { f.light_count += 1; }, Kind::Inconsistent);
  refused([](RawFrame& f) { f.width = 20000; }, Kind::Oversized);
  refused([](RawFrame& f) { f.height = 0; }, Kind::Inconsistent);
  refused([](RawFrame& f) { f.camera.fov_deg = std::numeric_limits<float>::infinity(); }, Kind::Inconsistent);

  // An object id a later update would index the scene with.
  auto poke_object = [](std::uint16_t value, std::size_t index) {
    return [=](RawFrame& f) { std::memcpy(f.layer("object").data.data() + 2 * index, &value, 2); };
  };
  why = refused(poke_object(static_cast<std::uint16_t>(limits_.object_count), 100), Kind::Inconsistent);
  EXPECT_NE(why.find("out of range"), std::string::npos) << why;
  refused(poke_object(0xFFFD, 5), Kind::Inconsistent);
  // A marker the layout does not use, and children below a miss.
  refused(poke_object(0xFFFE, 7), Kind::Inconsistent);
  std::size_t miss = 0;
  while (g_->object[miss] != GBuffer::kMiss) ++miss;
  auto poke_children = [](std::uint8_t value, std::size_t index) {
    return [=](RawFrame& f) { f.layer("children").data[index] = value; };
  };
  why = refused(poke_children(kReflectedChild, miss), Kind::Inconsistent);
  EXPECT_NE(why.find("below a miss"), std::string::npos) << why;
  // A mask that is no mask; a node count that disagrees with the masks (a node that no
  // tree holds); a mask that points past the tile's nodes.
  refused(poke_children(4, 0), Kind::Inconsistent);
  std::size_t parent = 0;
  while (g_->children[parent] == 0) ++parent;
  why = refused(poke_children(0, parent), Kind::Inconsistent);
  EXPECT_NE(why.find("no pixel's tree holds"), std::string::npos) << why;
  auto poke_start = [](std::uint32_t value, std::size_t index) {
    return [=](RawFrame& f) { std::memcpy(f.layer("tile_start").data.data() + 4 * index, &value, 4); };
  };
  why = refused(poke_start(g_->tile_start[1] - 1, 1), Kind::Inconsistent);
  EXPECT_NE(why.find("past the tile"), std::string::npos) << why;
  // A malformed offset table: out of order, not from 0, not to the node count.
  refused(poke_start(g_->tile_start[3] + 1, 2), Kind::Inconsistent);
  refused(poke_start(1, 0), Kind::Inconsistent);
  refused(poke_start(0xFFFFFFFFu, g_->tiles()), Kind::Inconsistent);
  refused(poke_start(static_cast<std::uint32_t>(g_->nodes()) + 1, 1), Kind::Inconsistent);
  // Light bits beyond the scene's lights.
  refused([](RawFrame& f) { f.layer("visible").data[1] = 0x80; }, Kind::Inconsistent);
  refused(
      [](RawFrame& f) {
        const float nan = std::numeric_limits<float>::quiet_NaN();
        std::memcpy(f.layer("tiles").data.data() + 8, &nan, 4);
      },
      Kind::Inconsistent);

  Limits small = limits_;
  small.max_raw_bytes = 1000;
  expect_refused(write_raw(good_), small, Kind::Oversized);
}

TEST_F(ProtocolRaw, RefusesPayloadsOfTheWrongSize) {
  auto compress = [](Bytes raw, std::uint8_t compression) {
    Bytes out;
    if (compression == 1) {
      out.resize(static_cast<std::size_t>(LZ4_compressBound(static_cast<int>(raw.size()))));
      out.resize(static_cast<std::size_t>(
          LZ4_compress_default(reinterpret_cast<const char*>(raw.data()), reinterpret_cast<char*>(out.data()),
                               static_cast<int>(raw.size()), static_cast<int>(out.size()))));
    } else {
      out.resize(ZSTD_compressBound(raw.size()));
      out.resize(ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 1));
    }
    return out;
  };
  for (const std::uint8_t compression : {1, 2}) {
    SCOPED_TRACE(compression == 1 ? "lz4" : "zstd");
    // Compressed right, it decodes.
    RawFrame ok = good_;
    for (RawLayer& l : ok.layers) {
      l.data = compress(l.data, compression);
      l.compression = compression;
    }
    const Message m = decode(write_raw(ok), limits_);
    ASSERT_TRUE(std::holds_alternative<FrameMsg>(m));
    expect_same_layers(*g_, *std::get<FrameMsg>(m).gbuffer);

    // Too short, too long, cut off, and garbage.
    for (const long delta : {-2L, 2L}) {
      RawFrame f = ok;
      RawLayer& l = f.layer("object");
      Bytes raw = good_.layer("object").data;
      raw.resize(static_cast<std::size_t>(static_cast<long>(raw.size()) + delta), 0);
      l.data = compress(raw, compression);
      // lz4 cannot tell a stream too long for its buffer from a corrupt one.
      expect_refused(write_raw(f), limits_,
                     compression == 1 && delta > 0 ? Kind::Malformed : Kind::Inconsistent);
    }
    RawFrame cut = ok;
    cut.layer("radiance").data.resize(cut.layer("radiance").data.size() / 2);
    expect_refused(write_raw(cut), limits_, Kind::Malformed);
    RawFrame garbage = ok;
    for (std::uint8_t& b : garbage.layer("visible").data) b = static_cast<std::uint8_t>(b * 37 + 11);
    try {
      decode(write_raw(garbage), limits_);
      ADD_FAILURE() << "garbage decompressed";
    } catch (const DecodeError&) {
    }
  }
  // A zstd frame that does not state its size.
  RawFrame f = good_;
  RawLayer& l = f.layer("primary_t");
  ZSTD_CCtx* cctx = ZSTD_createCCtx();
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_contentSizeFlag, 0);
  Bytes out(ZSTD_compressBound(l.data.size()));
  out.resize(ZSTD_compress2(cctx, out.data(), out.size(), l.data.data(), l.data.size()));
  ZSTD_freeCCtx(cctx);
  l.data = out;
  l.compression = 2;
  expect_refused(write_raw(f), limits_, Kind::Malformed);
}

// ---- Whatever the bytes, decode returns or throws DecodeError ----

// One decode of untrusted bytes; fails the test on anything but a clean refusal.
// Returns whether it decoded.
bool survive(const Bytes& bytes, const Limits& limits) {
  try {
    const Message m = decode(bytes, limits);
    if (const auto* f = std::get_if<FrameMsg>(&m)) {
      const GBuffer& g = *f->gbuffer;
      const std::size_t n = static_cast<std::size_t>(g.width()) * g.height();
      EXPECT_EQ(g.pixels(), n);
      EXPECT_TRUE(g.consistent());
      EXPECT_EQ(g.tiles(), static_cast<std::size_t>(g.tiles_x) * g.tiles_y);
    }
    return true;
  } catch (const DecodeError& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    return false;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "decode threw something else than DecodeError: " << e.what();
    return false;
  }
}

TEST(ProtocolMessages, RestAndPassRoundTrip) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  const RestMsg rest{7, 42, sample_view_state(scene).transforms, 16};
  EXPECT_EQ(std::get<RestMsg>(decode(encode(rest), limits)), rest);
  RestMsg short_rest = rest;
  short_rest.transforms.pop_back();
  expect_refused(encode(short_rest), limits, Kind::Inconsistent);
  RestMsg nan_rest = rest;
  nan_rest.transforms[0][3][0] = std::nanf("");
  expect_refused(encode(nan_rest), limits, Kind::Inconsistent);

  PassMsg pass{7, 0, 3, 12.5f, 99, Tracer(scene, 1).render(scene.camera(), 40, 24, nullptr, 3)};
  for (const Compression c : {Compression::None, Compression::Lz4, Compression::Zstd}) {
    const auto got = std::get<PassMsg>(decode(encode(pass, c), limits));
    EXPECT_EQ(got.rest_serial, 7u);
    EXPECT_EQ(got.sample, 3u);
    EXPECT_EQ(got.compute_ms, 12.5f);
    EXPECT_EQ(max_abs_diff(got.radiance, pass.radiance), 0.0f);  // bit for bit
  }
  Limits small = limits;
  small.max_width = 32;
  expect_refused(encode(pass, Compression::Lz4), small, Kind::Oversized);
  PassMsg nan_pass = pass;
  nan_pass.radiance.at(3, 4).y = std::numeric_limits<float>::infinity();
  expect_refused(encode(nan_pass, Compression::None), limits, Kind::Inconsistent);
  // Cut anywhere, a pass is refused, never read past its end.
  const Bytes full = encode(pass, Compression::Lz4);
  for (const double cut : {0.0, 0.1, 0.5, 0.9, 0.999})
    expect_refused(Bytes(full.begin(), full.begin() + static_cast<long>(cut * static_cast<double>(full.size()))),
                   limits, Kind::Malformed);
}

TEST(ProtocolMessages, HintsAndCandidateFramesRoundTrip) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  const HintsMsg hints{5, 42, sample_view_state(scene).transforms, {{2}, {3, 4, 5}}};
  EXPECT_EQ(std::get<HintsMsg>(decode(encode(hints), limits)), hints);
  EXPECT_STREQ(kind_name(Message{hints}), "hints");
  HintsMsg bad = hints;
  bad.candidates.push_back({});
  expect_refused(encode(bad), limits, Kind::Inconsistent);
  bad = hints;
  bad.candidates[1] = {4, 3};
  expect_refused(encode(bad), limits, Kind::Inconsistent);
  bad = hints;
  bad.candidates[0] = {static_cast<ObjectId>(scene.object_count())};
  expect_refused(encode(bad), limits, Kind::Inconsistent);
  bad = hints;
  bad.serial = 0;
  expect_refused(encode(bad), limits, Kind::Inconsistent);
  bad = hints;
  bad.candidates.assign(kMaxCandidates + 1, {1});
  expect_refused(encode(bad), limits, Kind::Oversized);

  // A candidate frame carries its selection (a frame of the view state does not).
  auto g = precompute(scene, scene.camera(), 40, 24, 1, {2});
  const auto candidate = std::get<FrameMsg>(decode(encode_frame(*g, 42, 0, Compression::Lz4, 1.0f, 2, {}, 5), limits));
  EXPECT_EQ(candidate.hint_serial, 5u);
  EXPECT_EQ(candidate.gbuffer->state.selection, std::vector<ObjectId>{2});
  const auto plain = std::get<FrameMsg>(decode(encode_frame(*g, 42, 0, Compression::Lz4, 1.0f, 2), limits));
  EXPECT_EQ(plain.hint_serial, 0u);
  EXPECT_TRUE(plain.gbuffer->state.selection.empty());
  g->state.selection.clear();
  expect_refused(encode_frame(*g, 42, 0, Compression::Lz4, 1.0f, 2, {}, 5), limits, Kind::Inconsistent);
}

TEST(ProtocolMalformed, EveryPrefixIsRefused) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  const std::vector<Bytes> messages{
      encode(Hello{kVersion, Role::Precompute, limits.scene_hash, "precompute"}),
      encode(sample_view_state(scene)),
      encode(Heartbeat{5, 6}),
      encode(ErrorMsg{1, "bad"}),
      encode(RestMsg{3, 42, sample_view_state(scene).transforms, 16}),
      encode(HintsMsg{4, 42, sample_view_state(scene).transforms, {{1}, {2, 3}}}),
  };
  // A cut may take only the padding at the end, behind the last string's terminator:
  // then the message is whole and must decode as it was sent.
  auto re_encode = [](const Message& m) {
    return std::visit(
        [](const auto& v) -> Bytes {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, FrameMsg> || std::is_same_v<T, PassMsg>)
            return {};
          else
            return encode(v);
        },
        m);
  };
  for (const Bytes& full : messages)
    for (std::size_t n = 0; n < full.size(); ++n) {
      const Bytes cut(full.begin(), full.begin() + static_cast<long>(n));
      try {
        const Message m = decode(cut, limits);
        EXPECT_EQ(re_encode(m), full) << "prefix of " << n << " of " << full.size() << " bytes";
        EXPECT_GE(n + 8, full.size());
      } catch (const DecodeError& e) {
        EXPECT_EQ(e.kind(), Kind::Malformed) << e.what();
      }
    }

  const auto g = precompute(scene, scene.camera(), 64, 36, 1, scene.desc().resolve("door"));
  for (const Compression c : {Compression::None, Compression::Lz4, Compression::Zstd}) {
    const Bytes frame = encode_frame(*g, 1, 0, c, 0.0f, 0);
    for (const double cut : {0.0, 0.01, 0.25, 0.5, 0.75, 0.99})
      expect_refused(Bytes(frame.begin(), frame.begin() + static_cast<long>(cut * frame.size())), limits,
                     Kind::Malformed);
  }
}

TEST(ProtocolMalformed, RandomBytesAndBitFlipsNeverCrash) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene);
  std::vector<Bytes> seeds{
      encode(Hello{kVersion, Role::Interact, limits.scene_hash, "interact"}),
      encode(sample_view_state(scene)),
      encode(Heartbeat{1, 2}),
      encode(Credit{4}),
      encode(Stats{1, 2, 3, 4, 5, 6, 7, 8, 9, 1.0f}),
      encode(ErrorMsg{2, "version"}),
  };
  // The precompute writes every entry it stores: the same inputs every run.
  const auto g = precompute(scene, scene.camera(), 24, 20, 2, scene.desc().resolve("door"));
  for (const Compression c : {Compression::None, Compression::Lz4, Compression::Zstd})
    seeds.push_back(encode_frame(*g, 1, 0, c, 0.0f, 0));
  for (const Bytes& s : seeds) ASSERT_TRUE(survive(s, limits));

  std::mt19937_64 rng(20240607);
  int decoded = 0, inputs = 0;
  // Random bytes, some behind a valid root offset and identifier so that the verifier
  // has something to chew on.
  for (int i = 0; i < 4000; ++i, ++inputs) {
    Bytes b(rng() % 300);
    for (auto& x : b) x = static_cast<std::uint8_t>(rng());
    if (b.size() >= 8 && i % 2 == 0) {
      const auto root = static_cast<std::uint32_t>(8 + 4 * (rng() % ((b.size() - 8) / 4 + 1)));
      std::memcpy(b.data(), &root, 4);
      std::memcpy(b.data() + 4, "SRAY", 4);
    }
    decoded += survive(b, limits);
  }
  // Valid messages with a few bits flipped, or a byte set to an extreme.
  for (int i = 0; i < 16000; ++i, ++inputs) {
    Bytes b = seeds[static_cast<std::size_t>(i) % seeds.size()];
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < flips; ++k) {
      const std::size_t at = rng() % b.size();
      if (rng() % 4 == 0)
        b[at] = rng() % 2 ? 0xFF : 0x00;
      else
        b[at] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
    }
    decoded += survive(b, limits);
  }
  std::printf("[ protocol ] %d malformed inputs, %d decoded anyway (flips in values), the rest refused\n",
              inputs, decoded);
}

}  // namespace
}  // namespace splitray::protocol

namespace splitray::protocol {
namespace {

// ---- Conformance: protocol/README.md's bytes of one Hello, ViewState and Frame ----

using Bytes = std::vector<std::uint8_t>;

// The blocks of hex that follow a "<!-- conformance: NAME -->" line of the README.
std::map<std::string, Bytes> conformance_blocks() {
  std::ifstream in(std::string(SPLITRAY_SOURCE_DIR) + "/protocol/README.md");
  std::map<std::string, Bytes> blocks;
  std::string line, name;
  const std::string marker = "<!-- conformance: ";
  while (std::getline(in, line)) {
    if (line.rfind(marker, 0) == 0) {
      name = line.substr(marker.size(), line.find(" -->") - marker.size());
      blocks[name];
    } else if (!name.empty() && line.rfind("    ", 0) == 0) {
      std::istringstream hex(line);
      std::string byte;
      while (hex >> byte) blocks[name].push_back(static_cast<std::uint8_t>(std::stoul(byte, nullptr, 16)));
    } else if (!name.empty() && !line.empty() && !blocks[name].empty()) {
      name.clear();
    }
  }
  return blocks;
}

std::string as_hex(const Bytes& b) {
  std::string out;
  char buf[4];
  for (std::size_t i = 0; i < b.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%02x", b[i]);
    out += (i % 16 == 0 ? "\n    " : " ") + std::string(buf);
  }
  return out;
}

// The messages the README's conformance section describes, field by field.
std::map<std::string, Bytes> conformance_messages() {
  const Camera camera{.eye = {0, 0, 5}, .target = {0, 0, 0}, .up = {0, 1, 0}, .fov_deg = 45};
  ViewStateMsg state{.version = 1, .views = {View{0, camera, 2, 1}}, .selection = {}, .transforms = {glm::mat4(1.0f)},
                     .depth = 0};
  // A 2x1 G-buffer of depth 0 without lights: pixel 0 hits object 0 at distance 2, pixel 1
  // misses; one tile, its beam empty.
  auto own = std::make_shared<GBufferLayers>();
  own->radiance = {glm::vec3(0.5f, 0.25f, 1.0f), glm::vec3(0.0f)};
  own->primary_t = {2.0f, std::numeric_limits<float>::infinity()};
  own->tile_start = {0, 2};
  own->object = {0, GBuffer::kMiss};
  own->visible = {0, 0};
  own->children = {0, 0};
  own->tile_beams = {Beam{}};
  GBuffer g;
  g.state = {camera, 2, 1, 0, {}, {glm::mat4(1.0f)}};
  g.tiles_x = g.tiles_y = 1;
  g.radiance = own->radiance;
  g.primary_t = own->primary_t;
  g.tile_start = own->tile_start;
  g.object = own->object;
  g.visible = own->visible;
  g.children = own->children;
  g.dir_oct = own->dir_oct;
  g.t_half = own->t_half;
  g.tile_beams = own->tile_beams;
  g.layers = own;
  return {{"Hello", encode(Hello{kVersion, Role::Interact, 0x0123456789abcdefull, "client"})},
          {"ViewState", encode(state)},
          {"Frame", encode_frame(g, 1, 0, Compression::None, 1.5f, 1000)}};
}

TEST(ProtocolConformance, TheEncoderWritesTheSpecsBytes) {
  const auto spec = conformance_blocks();
  for (const auto& [name, bytes] : conformance_messages()) {
    const auto it = spec.find(name);
    if (it == spec.end()) {
      ADD_FAILURE() << "protocol/README.md has no conformance block for " << name << "; the encoder writes"
                    << as_hex(bytes);
      continue;
    }
    EXPECT_EQ(it->second, bytes) << name << ": the encoder writes" << as_hex(bytes);
  }
}

}  // namespace
}  // namespace splitray::protocol
