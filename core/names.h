// The names a scene gives its parts and a user types: kept unique as a loader makes them,
// and the nearest known name offered when one typed is not known.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>

namespace splitray {

// Unique names as a loader hands them out: a base the first time, then base.1, base.2...
class NameSet {
 public:
  std::string take(const std::string& base);

 private:
  std::unordered_set<std::string> used_;
  std::unordered_map<std::string, std::size_t> next_;  // base.k is taken for every k below
};

// The known name a typed one most likely misspells: the nearest by edits (insertions,
// deletions, substitutions; ASCII case ignored) where they are at most a third of its
// length (at least one), else the one it starts with or that starts with it ("isometric"
// -> "iso"); empty where none is near. The first of equals wins.
std::string nearest_name(std::string_view typed, std::span<const std::string> known);
// "; did you mean 'NAME'?" for nearest_name(), or "" where none is near: for the end of an
// error message.
std::string did_you_mean(std::string_view typed, std::span<const std::string> known);

}  // namespace splitray
