// Writes the fuzz targets' seed corpus: valid inputs of every kind, small. Its output is
// kept in the repository (tests/fuzz/corpus/<target>/seed-*); run it again when a format
// changes:
//   build/release/tests/fuzz/fuzz_make_corpus tests/fuzz/corpus
// Regression inputs (regress-*) sit beside the seeds and are not touched here.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <iterator>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "protocol/messages.h"
#include "core/precompute.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "core/scene_io.h"
#include "protocol/shm_ring.h"
#include "core/tracer.h"

namespace {

using namespace splitray;
using namespace splitray::protocol;
using Bytes = std::vector<std::uint8_t>;
namespace fs = std::filesystem;

fs::path g_root;

void put(const std::string& target, const std::string& name, const void* data, std::size_t size) {
  const fs::path dir = g_root / target;
  fs::create_directories(dir);
  std::ofstream out(dir / ("seed-" + name), std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) throw Error("cannot write " + (dir / name).string());
}
void put(const std::string& target, const std::string& name, const Bytes& b) { put(target, name, b.data(), b.size()); }
void put(const std::string& target, const std::string& name, const std::string& s) {
  put(target, name, s.data(), s.size());
}

Bytes read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void append_u32(Bytes& b, std::uint32_t v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  b.insert(b.end(), p, p + 4);
}

// The demo scene with a coarse ball: every kind of object, material, light and group
// the demo has, in a few kilobytes.
SceneDesc small_demo() {
  SceneDesc s = demo_scene();
  for (ObjectDesc& o : s.objects)
    if (o.name == "glass_ball") o.mesh = sphere_mesh({0, 0, 0}, 0.7f, 4, o.mesh.materials.front());
  return s;
}

std::string base64(const Bytes& in) {
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::uint32_t n = (std::uint32_t{in[i]} << 16) | (i + 1 < in.size() ? std::uint32_t{in[i + 1]} << 8 : 0u) |
                            (i + 2 < in.size() ? std::uint32_t{in[i + 2]} : 0u);
    out += digits[(n >> 18) & 63];
    out += digits[(n >> 12) & 63];
    out += i + 1 < in.size() ? digits[(n >> 6) & 63] : '=';
    out += i + 2 < in.size() ? digits[n & 63] : '=';
  }
  return out;
}

// The box with a base colour texture of texture coordinates' own, the image embedded as
// a data URI: whole, and cut short (a broken image is a warning, never a crash).
void textured_seeds(const fs::path& tmp, const Bytes& box_gltf) {
  Image8 png{4, 4, {}};
  for (int i = 0; i < 16; ++i) png.rgb.insert(png.rgb.end(), {static_cast<std::uint8_t>(16 * i), 40, 200});
  write_png((tmp / "t.png").string(), png);
  const Bytes image = read_bytes(tmp / "t.png");
  auto doc = nlohmann::json::parse(box_gltf.begin(), box_gltf.end());
  doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", 0}};
  doc["textures"] = nlohmann::json::array({{{"source", 0}, {"sampler", 0}}});
  doc["samplers"] = nlohmann::json::array({{{"wrapS", 33648}, {"wrapT", 33071}}});
  // Texture coordinates: the positions' x and y, read as a VEC2 accessor of the same view.
  auto uv = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<int>()];
  uv["type"] = "VEC2";
  uv.erase("min");
  uv.erase("max");
  doc["accessors"].push_back(uv);
  doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = doc["accessors"].size() - 1;
  for (const auto& [name, bytes] : {std::pair{"textured.gltf", image}, std::pair{"textured_cut_png.gltf",
                                                                                  Bytes(image.begin(), image.begin() + 40)}}) {
    doc["images"] = nlohmann::json::array({{{"uri", "data:image/png;base64," + base64(bytes)}}});
    const std::string text = doc.dump();
    put("gltf", name, Bytes(text.begin(), text.end()));
  }
  // A small PNG that declares 40000 x 8000 texels in its header.
  Bytes huge = image;
  for (const auto& [at, side] : {std::pair{16, 40000u}, std::pair{20, 8000u}})
    for (int b = 0; b < 4; ++b) huge[static_cast<std::size_t>(at + b)] = static_cast<std::uint8_t>(side >> (24 - 8 * b));
  doc["images"] = nlohmann::json::array({{{"uri", "data:image/png;base64," + base64(huge)}}});
  const std::string text = doc.dump();
  put("gltf", "textured_huge_png.gltf", Bytes(text.begin(), text.end()));

  // As a GLB whose binary chunk holds the image, cut short, in a buffer view of its own.
  const Bytes cut(image.begin(), image.begin() + 40);
  doc["buffers"].push_back({{"byteLength", cut.size()}});
  std::swap(doc["buffers"][0], doc["buffers"].back());  // the GLB's chunk is buffer 0
  for (auto& view : doc["bufferViews"]) view["buffer"] = view["buffer"].get<int>() == 0 ? 1 : 0;
  doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 0}, {"byteLength", cut.size()}});
  doc["images"] = nlohmann::json::array({{{"bufferView", doc["bufferViews"].size() - 1}, {"mimeType", "image/png"}}});
  std::string json = doc.dump();
  while (json.size() % 4) json.push_back(' ');
  Bytes bin = cut;
  while (bin.size() % 4) bin.push_back(0);
  Bytes glb = {'g', 'l', 'T', 'F'};
  append_u32(glb, 2);
  append_u32(glb, static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
  append_u32(glb, static_cast<std::uint32_t>(json.size()));
  append_u32(glb, 0x4E4F534Au);  // "JSON"
  glb.insert(glb.end(), json.begin(), json.end());
  append_u32(glb, static_cast<std::uint32_t>(bin.size()));
  append_u32(glb, 0x004E4942u);  // "BIN"
  glb.insert(glb.end(), bin.begin(), bin.end());
  put("gltf", "textured_cut_png.glb", glb);
}

void gltf_seeds(const fs::path& tmp) {
  const fs::path path = tmp / "small.gltf";
  write_gltf(small_demo(), path.string());
  const Bytes text = read_bytes(path);
  put("gltf", "small_demo.gltf", text);
  // The same document as a GLB: header, then the JSON chunk padded with blanks to 4 bytes
  // (its buffer stays a data: URI).
  Bytes json = text;
  while (json.size() % 4) json.push_back(' ');
  Bytes glb = {'g', 'l', 'T', 'F'};
  append_u32(glb, 2);
  append_u32(glb, static_cast<std::uint32_t>(20 + json.size()));
  append_u32(glb, static_cast<std::uint32_t>(json.size()));
  append_u32(glb, 0x4E4F534Au);  // "JSON"
  glb.insert(glb.end(), json.begin(), json.end());
  put("gltf", "small_demo.glb", glb);

  SceneDesc tiny;
  Material m;
  m.name = "red";
  m.diffuse = {0.8f, 0.1f, 0.1f};
  const MaterialId red = tiny.add_material(m);
  add_object(tiny, "box", box_mesh({0, 0, 0}, {1, 1, 1}, red), glm::translate(glm::mat4(1.0f), {0, 1, 0}));
  tiny.lights.push_back({.name = "lamp", .type = Light::Type::Point, .position = {2, 4, 3}, .intensity = {9, 9, 9}});
  tiny.camera = {{0, 1, 5}, {0, 1, 0}, {0, 1, 0}, 45.0f};
  write_gltf(tiny, path.string());
  put("gltf", "box.gltf", read_bytes(path));
  textured_seeds(tmp, read_bytes(path));
}

void obj_seeds() {
  // The OBJ, then a line "#MTL" and the material library (see fuzz_obj.cpp).
  put("obj", "groups_and_materials.obj",
      "# groups, materials, normals, a relative index, a quad\nmtllib scene.mtl\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\n"
      "f 1 2 3\n"
      "g mirror\nusemtl shiny\nf 1//1 2//1 3//1 4//1\n"
      "g glass\nusemtl clear\nf 1 2 3\nf 1 3 -1\n"
      "usemtl bottle\nf 2 3 4\n"
      "o lamp\nusemtl fog\nvt 0 0\nf 4/1 3/1 2/1\n"
      "#MTL\n"
      "newmtl shiny\nKd 0.1 0.2 0.3\nKs 0.9 0.8 0.7\nNs 5000\nillum 3\n"
      "newmtl clear\nKd 0 0 0\nKs 1 1 1\nNs 200\nTf 0.8 0.9 1.0\nillum 7\n"
      "newmtl bottle\nKd 0.2 0.2 0.2\nd 0.5\nNi 1.33\nillum 4\n"
      "newmtl fog\nKd 1 1 1\nTr 0.75\nKe 0.5 0.5 0\nillum 2\n");
  put("obj", "plain.obj", "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 2 3 4\n");
}

void script_seeds() {
  put("script", "every_key.json",
      R"({"frames": [{"camera": {"eye": [0, 2, 8], "target": [0, 0.5, 0], "up": [0, 1, 0], "fov_deg": 40}},)"
      R"( {"select": ["door"]}, {"translate": {"object": "door", "by": [0.1, 0, 0]}},)"
      R"( {"rotate": {"object": "door", "axis": [0, 1, 0], "deg": 10, "pivot": [1, 0, 0]}},)"
      R"( {"rotate": {"object": "glass_ball", "axis": [1, 0, 0], "deg": -5}}, {"select": []}, {},)"
      R"( {"head": {"position": [0.3, 1.5, 4.5], "right": [1, 0, 0]}}, {"head": {"position": [0, 1.7, 4]}}]})");
  put("script", "empty.json", R"({"frames": []})");
}

void decode_seeds() {
  Scene scene(demo_scene());
  const std::uint64_t hash = scene_hash(scene.desc());
  put("decode", "hello", encode(Hello{kVersion, Role::Interact, hash, "interact"}));
  ViewStateMsg v;
  v.version = 3;
  v.views.push_back({1, scene.camera(), 64, 36});
  v.views.push_back({2, {{1, 2, 3}, {0, 1, 0}, {0, 1, 0.5f}, 30.0f}, 32, 16});
  v.selection = scene.desc().resolve("door");
  for (ObjectId id = 0; id < scene.object_count(); ++id) v.transforms.push_back(scene.transform(id));
  v.depth = 2;
  put("decode", "view_state", encode(v));
  put("decode", "heartbeat", encode(Heartbeat{7, 123456789}));
  put("decode", "credit", encode(Credit{2}));
  put("decode", "stats", encode(Stats{1, 2, 3, 4, 5, 6, 7, 8, 9, 1.5f}));
  put("decode", "error", encode(ErrorMsg{static_cast<std::uint32_t>(ErrorCode::Malformed), "bad"}));
  put("decode", "rest", encode(RestMsg{2, 3, v.transforms, 16}));
  put("decode", "hints", encode(HintsMsg{2, 3, v.transforms, {{1}, {2, 3}}}));
  put("decode", "pass_lz4", encode(PassMsg{2, 1, 5, 0.5f, 9, Tracer(scene, 1).render(scene.camera(), 12, 8, nullptr, 5)},
                                   Compression::Lz4));
  // Frames small enough to mutate quickly, at depths 1 and 2, in each compression.
  const auto g1 = precompute(scene, scene.camera(), 16, 12, 1, scene.desc().resolve("door"));
  const auto g2 = precompute(scene, scene.camera(), 20, 17, 2, scene.desc().resolve("glass_ball"));
  put("decode", "frame_none", encode_frame(*g1, 3, 1, Compression::None, 1.0f, 5));
  put("decode", "frame_lz4", encode_frame(*g1, 3, 1, Compression::Lz4, 1.0f, 5));
  put("decode", "frame_zstd_depth2", encode_frame(*g2, 4, 2, Compression::Zstd, 1.0f, 5));
  put("decode", "frame_candidate", encode_frame(*g1, 3, 1, Compression::Lz4, 1.0f, 5, {}, 2));
  // Sparse trees deep enough to branch far: depth 8 over six tiles, edge tiles partial, so
  // that mutations reach the tile starts, the children masks and the tile boundaries.
  const auto g8 = precompute(scene, scene.camera(), 40, 20, 8, scene.desc().resolve("door"));
  put("decode", "frame_none_depth8", encode_frame(*g8, 5, 1, Compression::None, 1.0f, 5));
}

// The segment of a real ring with one published frame, as a reader finds it.
void shm_ring_seeds() {
  for (const bool checksum : {true, false}) {
    const std::string name = "/splitray-corpus-" + std::to_string(getpid());
    ShmRing ring = ShmRing::create(name, 64, ShmRing::kMinSlots, checksum);
    for (int frame = 0; frame < 2; ++frame) {
      auto span = ring.begin_write(48);
      for (std::size_t i = 0; i < span.size(); ++i) span[i] = static_cast<std::uint8_t>(i * 7 + frame);
      ring.publish(40);
    }
    const int fd = shm_open(name.c_str(), O_RDONLY, 0);
    struct stat st;
    if (fd < 0 || fstat(fd, &st) != 0) throw Error("cannot read back " + name);
    Bytes b(static_cast<std::size_t>(st.st_size));
    if (pread(fd, b.data(), b.size(), 0) != static_cast<ssize_t>(b.size())) throw Error("short read of " + name);
    close(fd);
    put("shm_ring", checksum ? "two_frames_checksum" : "two_frames", b);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR\n", argv[0]);
    return 2;
  }
  try {
    g_root = argv[1];
    const fs::path tmp = fs::temp_directory_path() / ("splitray-corpus-" + std::to_string(getpid()));
    fs::create_directories(tmp);
    gltf_seeds(tmp);
    fs::remove_all(tmp);
    obj_seeds();
    script_seeds();
    decode_seeds();
    shm_ring_seeds();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", one_line(e.what()).c_str());
    return 1;
  }
  return 0;
}
