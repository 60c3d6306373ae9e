// The G-buffer's layers, once: their names, their element types and what they have one
// element per. The precompute sizes them from this table, GBuffer::bytes_per_pixel sums
// it, and the frame codec sends, checks and receives exactly these layers in this order
// (protocol/README.md, "The layers of a frame", is its description for other languages).
#pragma once

#include <array>
#include <cstddef>

namespace splitray {

// An element as it lies in memory and on the wire (little-endian).
enum class Element { F32, F32x3, U8, U16, U32, Beam };

inline constexpr std::size_t element_bytes(Element e) {
  switch (e) {
    case Element::F32:
    case Element::U32:
      return 4;
    case Element::F32x3:
      return 12;
    case Element::U8:
      return 1;
    case Element::U16:
      return 2;
    case Element::Beam:
      return 19 * 4;  // origin lo, hi; dir lo, hi; box lo, hi; tmax
  }
  return 0;
}

// The width of an element's scalars (a float's 4 bytes of an F32x3, a beam's floats): the
// lanes that a compressed layer's bytes are transposed in (protocol/README.md, "shuffle").
inline constexpr std::size_t scalar_bytes(Element e) {
  switch (e) {
    case Element::F32:
    case Element::F32x3:
    case Element::U32:
    case Element::Beam:
      return 4;
    case Element::U8:
      return 1;
    case Element::U16:
      return 2;
  }
  return 1;
}

// What a layer has one element per.
enum class Per {
  Pixel,          // P = width * height, row-major from the top-left
  TileEdge,       // T + 1: where each tile's nodes start, then where the last one's end
  Node,           // N, every node of every pixel's tree
  SecondaryNode,  // every node but the primaries: N - P
  TileBeam,       // T x (1 + lights): a tile's secondary beam, then one per light
};

// The nodes of a tile lie together: tiles row-major, within a tile its pixels row-major,
// within a pixel its tree depth-first (a node, its reflected subtree, its refracted
// subtree). Node 0 of a pixel is its primary ray. Only traced nodes are stored; each says
// which children follow it (`children`), so a tile's trees are walked from its start.
enum LayerId : int {
  kRadiance,
  kPrimaryT,
  kTileStart,
  kObject,
  kVisible,
  kChildren,
  kDirOct,
  kTHalf,
  kTiles,
  kLayerCount
};

struct LayerInfo {
  const char* name;
  Element element;
  Per per;
};

inline constexpr std::array<LayerInfo, kLayerCount> kGBufferLayers{{
    {"radiance", Element::F32x3, Per::Pixel},       // I(R), the pixel against R alone
    {"primary_t", Element::F32, Per::Pixel},        // R's primary hit distance (exact); +inf: miss
    {"tile_start", Element::U32, Per::TileEdge},    // index of each tile's first node; then N
    {"object", Element::U16, Per::Node},            // the object of R's hit, or kMiss
    {"visible", Element::U16, Per::Node},           // R-visible lights, one bit each
    {"children", Element::U8, Per::Node},           // bit 0: a reflected child follows; bit 1: refracted
    {"dir_oct", Element::U32, Per::SecondaryNode},  // octahedral direction (culling only)
    {"t_half", Element::U16, Per::SecondaryNode},   // half-float length, rounded up (culling only)
    {"tiles", Element::Beam, Per::TileBeam},        // per tile, bounds of its stored rays
}};

// How many of each a G-buffer holds; from these every layer's size follows. Nodes are at
// least one a pixel (its primary).
struct LayerShape {
  std::size_t pixels = 0, nodes = 0, tiles = 0, lights = 0;

  std::size_t elements(Per per) const {
    switch (per) {
      case Per::Pixel:
        return pixels;
      case Per::TileEdge:
        return tiles + 1;
      case Per::Node:
        return nodes;
      case Per::SecondaryNode:
        return nodes - pixels;
      case Per::TileBeam:
        return tiles * (1 + lights);
    }
    return 0;
  }
  std::size_t elements(int layer) const { return elements(kGBufferLayers[layer].per); }
  std::size_t bytes(int layer) const { return elements(layer) * element_bytes(kGBufferLayers[layer].element); }
  std::size_t total_bytes() const {
    std::size_t sum = 0;
    for (int i = 0; i < kLayerCount; ++i) sum += bytes(i);
    return sum;
  }
};

}  // namespace splitray
