// The shared-memory ring's reader, which trusts nothing of a segment beyond what fstat
// says (shm_ring.h): each input becomes the whole segment, which ShmRing::open() and
// claim_latest() must refuse with splitray::Error or read within its bounds.
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "protocol/shm_ring.h"

namespace {

// A name of this process's own, so that parallel runs do not meet.
const std::string& segment_name() {
  static const std::string name = "/splitray-fuzz-" + std::to_string(getpid());
  return name;
}

void write_segment(const std::uint8_t* data, std::size_t size) {
  shm_unlink(segment_name().c_str());
  const int fd = shm_open(segment_name().c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  if (fd < 0 || ftruncate(fd, static_cast<off_t>(size)) != 0) std::abort();
  for (std::size_t done = 0; done < size;) {
    const ssize_t n = pwrite(fd, data + done, size - done, static_cast<off_t>(done));
    if (n <= 0) std::abort();
    done += static_cast<std::size_t>(n);
  }
  close(fd);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using splitray::protocol::ShmRing;
  write_segment(data, size);
  try {
    if (auto ring = ShmRing::open(segment_name())) {
      ring->heartbeats();
      ring->writer_alive(std::chrono::milliseconds(1));
      std::uint64_t sum = 0;
      for (int i = 0; i < 2; ++i)
        if (const auto claim = ring->claim_latest(i == 0 ? 0 : ring->latest_sequence() - 1)) {
          for (const std::uint8_t b : claim->bytes) sum += b;  // every byte the reader may use
          ring->still_valid(*claim);
        }
      ring->release();
      volatile std::uint64_t sink = sum;
      (void)sink;
    }
  } catch (const splitray::Error&) {
    // A clean refusal. Any other exception escapes and is reported as a crash.
  }
  shm_unlink(segment_name().c_str());
  return 0;
}
