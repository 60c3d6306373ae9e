// A small stand-in for libFuzzer, so that every fuzz target also runs as a bounded ctest
// with any compiler: each corpus file once, then mutated inputs (bit flips, byte sets,
// inserts, deletes, duplications, splices of two corpus files) from a fixed seed, until a
// number of inputs or a time cap is reached. The same seed gives the same inputs.
//
//   fuzz_X [--runs N] [--seed S] [--max-seconds T] [--max-len L] CORPUS_DIR_OR_FILE...
//
// An input that crashes (a signal, a sanitizer report, an escaping exception) is written
// to crash-<target>-corpus-<i> or crash-<target>-seed<S>-<i> in the working directory
// first, ready to be added to the corpus as a regression input.
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
// Present when built with a sanitizer: it then calls us before it exits on a report.
extern "C" void __sanitizer_set_death_callback(void (*callback)()) __attribute__((weak));

namespace {

using Bytes = std::vector<std::uint8_t>;

// What runs now, for the crash handlers (which may only use async-signal-safe calls).
const Bytes* g_current = nullptr;
char g_crash_path[512] = "";

void save_current() {
  if (!g_current || !g_crash_path[0]) return;
  const int fd = ::open(g_crash_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) return;
  std::size_t done = 0;
  while (done < g_current->size()) {
    const ssize_t n = ::write(fd, g_current->data() + done, g_current->size() - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  static const char note[] = "fuzz driver: the failing input is saved as ";
  (void)!::write(2, note, sizeof note - 1);
  (void)!::write(2, g_crash_path, std::strlen(g_crash_path));
  (void)!::write(2, "\n", 1);
  g_current = nullptr;
}

void on_signal(int sig) {
  save_current();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

Bytes read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Values that often sit on an edge: sizes, counts, signs.
constexpr std::uint8_t kInteresting[] = {0x00, 0x01, 0x7F, 0x80, 0xFF, 0x10, 0x40, 0x20, 0x0A, 0x22};

Bytes mutate(const std::vector<Bytes>& corpus, std::mt19937_64& rng, std::size_t max_len) {
  auto pick = [&](std::size_t n) { return n ? static_cast<std::size_t>(rng() % n) : 0; };
  Bytes b = corpus.empty() ? Bytes{} : corpus[pick(corpus.size())];
  const int steps = 1 + static_cast<int>(rng() % 4);
  for (int s = 0; s < steps; ++s) {
    switch (rng() % 7) {
      case 0:  // flip a bit
        if (!b.empty()) b[pick(b.size())] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        break;
      case 1:  // set a byte to an edge value
        if (!b.empty()) b[pick(b.size())] = kInteresting[pick(std::size(kInteresting))];
        break;
      case 2: {  // insert random bytes
        const std::size_t at = pick(b.size() + 1), n = 1 + pick(8);
        Bytes ins(n);
        for (auto& x : ins) x = static_cast<std::uint8_t>(rng());
        b.insert(b.begin() + static_cast<long>(at), ins.begin(), ins.end());
        break;
      }
      case 3: {  // delete a range
        if (b.empty()) break;
        const std::size_t at = pick(b.size()), n = 1 + pick(std::min<std::size_t>(b.size() - at, 64));
        b.erase(b.begin() + static_cast<long>(at), b.begin() + static_cast<long>(at + n));
        break;
      }
      case 4: {  // duplicate a range
        if (b.empty()) break;
        const std::size_t at = pick(b.size()), n = 1 + pick(std::min<std::size_t>(b.size() - at, 64));
        const Bytes part(b.begin() + static_cast<long>(at), b.begin() + static_cast<long>(at + n));
        b.insert(b.begin() + static_cast<long>(pick(b.size() + 1)), part.begin(), part.end());
        break;
      }
      case 5: {  // splice: our head, another file's tail
        if (corpus.empty()) break;
        const Bytes& other = corpus[pick(corpus.size())];
        b.resize(pick(b.size() + 1));
        const std::size_t from = pick(other.size() + 1);
        b.insert(b.end(), other.begin() + static_cast<long>(from), other.end());
        break;
      }
      default: {  // overwrite a piece with another file's bytes from the same place
        if (corpus.empty() || b.empty()) break;
        const Bytes& other = corpus[pick(corpus.size())];
        const std::size_t at = pick(b.size());
        const std::size_t n = std::min({b.size() - at, other.size() > at ? other.size() - at : 0, pick(32) + 1});
        std::copy_n(other.begin() + static_cast<long>(at), n, b.begin() + static_cast<long>(at));
        break;
      }
    }
  }
  if (b.size() > max_len) b.resize(max_len);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  long runs = 2000;
  std::uint64_t seed = 1;
  double max_seconds = 10.0;
  std::size_t max_len = 1 << 20;
  std::vector<std::filesystem::path> inputs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--runs" && has_value)
      runs = std::atol(argv[++i]);
    else if (a == "--seed" && has_value)
      seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--max-seconds" && has_value)
      max_seconds = std::atof(argv[++i]);
    else if (a == "--max-len" && has_value)
      max_len = static_cast<std::size_t>(std::atol(argv[++i]));
    else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr, "usage: %s [--runs N] [--seed S] [--max-seconds T] [--max-len L] CORPUS...\n", argv[0]);
      return 2;
    } else
      inputs.emplace_back(a);
  }

  // Corpus files in a fixed order, so that a seed always means the same inputs.
  std::vector<std::filesystem::path> files;
  for (const auto& p : inputs) {
    if (std::filesystem::is_directory(p)) {
      for (const auto& e : std::filesystem::recursive_directory_iterator(p))
        if (e.is_regular_file()) files.push_back(e.path());
    } else if (std::filesystem::is_regular_file(p)) {
      files.push_back(p);
    } else {
      std::fprintf(stderr, "%s: no such corpus file or folder\n", p.c_str());
      return 2;
    }
  }
  std::sort(files.begin(), files.end());
  std::vector<Bytes> corpus;
  for (const auto& f : files) corpus.push_back(read_file(f));

  const std::string target = std::filesystem::path(argv[0]).filename().string();
  std::set_terminate([] {
    save_current();
    std::abort();
  });
  if (__sanitizer_set_death_callback) __sanitizer_set_death_callback(save_current);
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) ::signal(sig, on_signal);

  auto run_one = [&](const Bytes& b, const std::string& label) {
    std::snprintf(g_crash_path, sizeof g_crash_path, "crash-%s-%s", target.c_str(), label.c_str());
    g_current = &b;
    // A copy of exactly its size, so that a read past the end is a read past the buffer.
    const std::unique_ptr<std::uint8_t[]> exact(new std::uint8_t[std::max<std::size_t>(b.size(), 1)]);
    std::copy(b.begin(), b.end(), exact.get());
    LLVMFuzzerTestOneInput(exact.get(), b.size());
    g_current = nullptr;
  };

  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  for (std::size_t i = 0; i < corpus.size(); ++i) run_one(corpus[i], "corpus-" + std::to_string(i));
  std::mt19937_64 rng(seed);
  long done = 0;
  for (; done < runs && elapsed() < max_seconds; ++done)
    run_one(mutate(corpus, rng, max_len), "seed" + std::to_string(seed) + "-" + std::to_string(done));
  std::printf("%s: %zu corpus inputs, %ld mutated inputs (seed %llu), %.1f s\n", target.c_str(), corpus.size(),
              done, static_cast<unsigned long long>(seed), elapsed());
  return 0;
}
