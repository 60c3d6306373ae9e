#include "core/names.h"

#include <algorithm>
#include <cctype>
#include <vector>

namespace splitray {

std::string NameSet::take(const std::string& base) {
  if (used_.insert(base).second) return base;
  std::size_t& k = next_[base];
  for (k = std::max<std::size_t>(k, 1);; ++k) {
    std::string candidate = base + "." + std::to_string(k);
    if (used_.insert(candidate).second) return candidate;
  }
}

namespace {

char lower(char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

// Levenshtein distance, case ignored, over two rows.
std::size_t edits(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1), next(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    next[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      next[j] = std::min({row[j] + 1, next[j - 1] + 1, row[j - 1] + (lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1)});
    std::swap(row, next);
  }
  return row[b.size()];
}

bool starts_with(std::string_view s, std::string_view prefix) {
  return prefix.size() <= s.size() &&
         std::equal(prefix.begin(), prefix.end(), s.begin(), [](char x, char y) { return lower(x) == lower(y); });
}

}  // namespace

std::string nearest_name(std::string_view typed, std::span<const std::string> known) {
  const std::size_t allowed = std::max<std::size_t>(1, typed.size() / 3);
  const std::string* best = nullptr;
  std::size_t best_edits = allowed + 1;
  for (const std::string& k : known)
    if (const std::size_t e = edits(typed, k); e < best_edits) {
      best = &k;
      best_edits = e;
    }
  if (best) return *best;
  for (const std::string& k : known)
    if (!k.empty() && !typed.empty() && (starts_with(typed, k) || starts_with(k, typed))) return k;
  return {};
}

std::string did_you_mean(std::string_view typed, std::span<const std::string> known) {
  const std::string near = nearest_name(typed, known);
  return near.empty() ? std::string() : "; did you mean '" + near + "'?";
}

}  // namespace splitray
