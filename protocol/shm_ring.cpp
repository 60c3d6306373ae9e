#include "protocol/shm_ring.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <cerrno>
#include <cstring>
#include <limits>
#include <new>
#include <random>
#include <system_error>
#include <utility>

#include "core/clock.h"
#include "core/error.h"

namespace splitray::protocol {
namespace {

// --- The layout in the segment ---
// [Header, padded to whole pages][slot 0][slot 1]...; a slot is a SlotHeader (one cache line)
// followed by its payload (so 64-byte aligned), the whole padded to whole pages. The
// reader maps the slots read-only and only the header pages writable (for its claim).
constexpr std::uint64_t kMagic = 0x474E5254494C5053ull;  // "SPLITRNG" in memory (little-endian)
constexpr std::uint32_t kLayoutVersion = 1;
constexpr std::uint32_t kFlagChecksum = 1;
constexpr std::size_t kMaxSlotBytes = std::size_t{1} << 40;
constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;
constexpr int kMaxNameChars = 255;
// The latest published frame as one word, so the reader reads sequence and slot together.
constexpr int kSlotBits = 16;
constexpr std::uint64_t kSlotMask = (std::uint64_t{1} << kSlotBits) - 1;

static_assert(std::atomic<std::uint64_t>::is_always_lock_free &&
                  std::atomic<std::int64_t>::is_always_lock_free &&
                  std::atomic<std::int32_t>::is_always_lock_free,
              "the ring's atomics live in memory shared between processes: they must be lock-free");
static_assert(sizeof(std::atomic<std::uint64_t>) == sizeof(std::uint64_t) &&
              sizeof(std::atomic<std::int32_t>) == sizeof(std::int32_t));
static_assert(ShmRing::kMaxSlots <= static_cast<int>(kSlotMask));

struct alignas(64) Header {
  std::atomic<std::uint64_t> magic;  // stored last (release): a reader that sees it sees the rest
  std::uint32_t layout_version;
  std::uint32_t flags;
  std::uint32_t slot_count;
  std::uint32_t header_bytes;
  std::uint64_t slot_bytes;   // payload capacity of a slot
  std::uint64_t slot_stride;  // bytes from one slot to the next
  std::int64_t writer_pid;
  std::uint64_t generation;
  // Written by the writer.
  alignas(64) std::atomic<std::uint64_t> heartbeat_count;
  std::atomic<std::int64_t> heartbeat_ns;  // steady (monotonic) clock, the same for all processes
  std::atomic<std::uint64_t> latest;       // (sequence << kSlotBits) | slot; 0 = nothing published
  std::atomic<std::int32_t> writing;       // the slot begin_write() took until publish(), -1 none
  // Written by the reader, on its own cache line.
  alignas(64) std::atomic<std::int32_t> claimed;  // -1 none
};
static_assert(sizeof(Header) == 192);

struct alignas(64) SlotHeader {
  // Seqlock: 2 * frame sequence once published, odd while a frame is being written.
  std::atomic<std::uint64_t> sequence;
  std::atomic<std::uint64_t> size;
  std::atomic<std::uint64_t> checksum;
};
static_assert(sizeof(SlotHeader) == 64);

// --- XXH64 ---
constexpr std::uint64_t kP1 = 0x9E3779B185EBCA87ull, kP2 = 0xC2B2AE3D27D4EB4Full, kP3 = 0x165667B19E3779F9ull,
                        kP4 = 0x85EBCA77C2B2AE63ull, kP5 = 0x27D4EB2F165667C5ull;

inline std::uint64_t read64(const std::uint8_t* p) {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
inline std::uint32_t read32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
inline std::uint64_t xxh_round(std::uint64_t acc, std::uint64_t input) {
  return std::rotl(acc + input * kP2, 31) * kP1;
}
inline std::uint64_t xxh_merge(std::uint64_t acc, std::uint64_t v) {
  return (acc ^ xxh_round(0, v)) * kP1 + kP4;
}

// --- Helpers ---
std::string errno_text(int err) { return std::system_category().message(err); }

[[noreturn]] void fail(const std::string& name, const std::string& what, int err) {
  throw Error(one_line("shared-memory ring " + name + ": " + what + ": " + errno_text(err)));
}
[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw Error(one_line("shared-memory ring " + name + ": " + what));
}

// The writer's lock lives beside the ring, as NAME + kLockSuffix: a ring name leaves room for it.
constexpr const char* kLockSuffix = ".lock";
constexpr std::size_t kMaxRingNameChars = kMaxNameChars - 5;


std::size_t page_bytes() { return static_cast<std::size_t>(sysconf(_SC_PAGESIZE)); }
std::size_t round_up(std::size_t n, std::size_t to) { return (n + to - 1) / to * to; }

// Closes a descriptor when leaving the scope.
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Whether `name` refers to the segment (dev, ino): 1 yes, 0 no (or absent), -errno on error.
int names_segment(const std::string& name, unsigned long long dev, unsigned long long ino) {
  Fd f{shm_open(name.c_str(), O_RDONLY, 0)};
  if (f.fd < 0) return errno == ENOENT ? 0 : -errno;
  struct stat st;
  if (fstat(f.fd, &st) != 0) return -errno;
  return (static_cast<unsigned long long>(st.st_dev) == dev &&
          static_cast<unsigned long long>(st.st_ino) == ino)
             ? 1
             : 0;
}

Header* header_of(void* base) { return static_cast<Header*>(base); }

SlotHeader* slot_at(void* base, std::size_t header_bytes, std::size_t stride, int i) {
  return reinterpret_cast<SlotHeader*>(static_cast<char*>(base) + header_bytes +
                                       static_cast<std::size_t>(i) * stride);
}

std::uint64_t random_generation() {
  std::random_device rd;
  std::uint64_t g = (std::uint64_t{rd()} << 32) ^ rd() ^ static_cast<std::uint64_t>(now_ns()) ^
                    (static_cast<std::uint64_t>(getpid()) << 17);
  return g ? g : 1;
}

}  // namespace

std::uint64_t payload_checksum(std::span<const std::uint8_t> bytes) {
  const std::uint8_t* p = bytes.data();
  const std::uint8_t* const end = p + bytes.size();
  std::uint64_t h;
  if (bytes.size() >= 32) {
    // Four independent lanes keep the multipliers busy: about memory speed.
    std::uint64_t v1 = kP1 + kP2, v2 = kP2, v3 = 0, v4 = -kP1;
    const std::uint8_t* const limit = end - 32;
    do {
      v1 = xxh_round(v1, read64(p));
      v2 = xxh_round(v2, read64(p + 8));
      v3 = xxh_round(v3, read64(p + 16));
      v4 = xxh_round(v4, read64(p + 24));
      p += 32;
    } while (p <= limit);
    h = std::rotl(v1, 1) + std::rotl(v2, 7) + std::rotl(v3, 12) + std::rotl(v4, 18);
    h = xxh_merge(h, v1);
    h = xxh_merge(h, v2);
    h = xxh_merge(h, v3);
    h = xxh_merge(h, v4);
  } else {
    h = kP5;
  }
  h += bytes.size();
  for (; p + 8 <= end; p += 8) h = std::rotl(h ^ xxh_round(0, read64(p)), 27) * kP1 + kP4;
  if (p + 4 <= end) {
    h = std::rotl(h ^ (std::uint64_t{read32(p)} * kP1), 23) * kP2 + kP3;
    p += 4;
  }
  for (; p < end; ++p) h = std::rotl(h ^ (std::uint64_t{*p} * kP5), 11) * kP1;
  h ^= h >> 33;
  h *= kP2;
  h ^= h >> 29;
  h *= kP3;
  h ^= h >> 32;
  return h;
}

void ShmRing::check_name(const std::string& name) {
  const bool ok = name.size() >= 2 && name.size() <= kMaxRingNameChars && name[0] == '/' &&
                  name.find('/', 1) == std::string::npos && name != "/." && name != "/..";
  if (!ok)
    throw Error(one_line("shared-memory ring name '" + name + "': must be '/' and 1 to " +
                         std::to_string(kMaxRingNameChars - 1) + " characters without another '/'"));
}

ShmWriterLock::ShmWriterLock(const std::string& ring_name) : name_(ring_name + kLockSuffix) {
  ShmRing::check_name(ring_name);
  // The lock is an flock on a small shared-memory object. Its holder unlinks the name when
  // it is done; one that locked a name just unlinked so tries again on the new object, so
  // that two writers can never hold locks on two different objects of one name.
  for (int attempt = 0; attempt < 8; ++attempt) {
    Fd f{shm_open(name_.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0600)};
    if (f.fd < 0) fail(ring_name, "shm_open of its lock " + name_, errno);
    if (flock(f.fd, LOCK_EX | LOCK_NB) != 0) {
      if (errno != EWOULDBLOCK) fail(ring_name, "flock of its lock " + name_, errno);
      long pid = 0;
      (void)!pread(f.fd, &pid, sizeof pid, 0);
      throw Error(one_line("shared-memory ring " + ring_name + " is in use by another precompute node" +
                           (pid > 0 ? " (pid " + std::to_string(pid) + ")" : std::string()) +
                           ": give each its own --shm name"));
    }
    struct stat st;
    if (fstat(f.fd, &st) != 0) fail(ring_name, "fstat of its lock", errno);
    if (names_segment(name_, st.st_dev, st.st_ino) != 1) continue;  // unlinked meanwhile
    const long pid = getpid();
    if (ftruncate(f.fd, sizeof pid) == 0) (void)!pwrite(f.fd, &pid, sizeof pid, 0);
    fd_ = std::exchange(f.fd, -1);
    return;
  }
  fail(ring_name, "its lock " + name_ + " keeps being replaced");
}

ShmWriterLock::~ShmWriterLock() {
  if (fd_ < 0) return;
  shm_unlink(name_.c_str());  // while still holding it: see the constructor
  ::close(fd_);
}

ShmRing ShmRing::create(const std::string& name, std::size_t slot_bytes, int slots, bool checksum) {
  check_name(name);
  if (slots < kMinSlots || slots > kMaxSlots)
    fail(name, "needs " + std::to_string(kMinSlots) + " to " + std::to_string(kMaxSlots) + " slots, not " +
                   std::to_string(slots));
  if (slot_bytes == 0 || slot_bytes > kMaxSlotBytes)
    fail(name, "slot size " + std::to_string(slot_bytes) + " bytes is out of range");
  const std::size_t page = page_bytes();
  const std::size_t header_bytes = round_up(sizeof(Header), page);
  const std::size_t stride = round_up(sizeof(SlotHeader) + slot_bytes, page);
  const std::size_t total = header_bytes + stride * static_cast<std::size_t>(slots);

  // A segment of this name is taken to be a crashed writer's: replace it (its readers see
  // replaced()).
  const std::uint64_t generation = random_generation();
  Fd f;
  for (int attempt = 0; attempt < 3 && f.fd < 0; ++attempt) {
    f.fd = shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
    if (f.fd < 0 && errno != EEXIST) fail(name, "shm_open", errno);
    if (f.fd < 0 && shm_unlink(name.c_str()) != 0 && errno != ENOENT)
      fail(name, "shm_unlink of the old one", errno);
  }
  if (f.fd < 0) fail(name, "shm_open", EEXIST);
  // From here a failure removes the half-made segment again.
  struct Unlink {
    const std::string& name;
    bool armed = true;
    ~Unlink() {
      if (armed) shm_unlink(name.c_str());
    }
  } unlink_on_failure{name};

  if (ftruncate(f.fd, static_cast<off_t>(total)) != 0)
    fail(name, "ftruncate to " + std::to_string(total), errno);
  // Reserve the memory now: a /dev/shm too small for the ring would otherwise show up as a
  // SIGBUS on some later write into a slot.
  int err;
  do err = posix_fallocate(f.fd, 0, static_cast<off_t>(total));
  while (err == EINTR);
  if (err != 0 && err != EOPNOTSUPP && err != EINVAL)
    fail(name, "reserving " + std::to_string(total >> 20) + " MiB of shared memory", err);
  struct stat st;
  if (fstat(f.fd, &st) != 0) fail(name, "fstat", errno);
  void* base = mmap(nullptr, total, PROT_READ | PROT_WRITE, MAP_SHARED, f.fd, 0);
  if (base == MAP_FAILED) fail(name, "mmap of " + std::to_string(total) + " bytes", errno);

  ShmRing ring;
  ring.name_ = name;
  ring.writer_ = true;
  ring.base_ = base;
  ring.mapped_bytes_ = total;
  ring.header_bytes_ = header_bytes;
  ring.slot_stride_ = stride;
  ring.slot_bytes_ = slot_bytes;
  ring.slots_ = slots;
  ring.checksum_ = checksum;
  ring.generation_ = generation;
  ring.writer_pid_ = static_cast<long>(getpid());
  ring.dev_ = static_cast<unsigned long long>(st.st_dev);
  ring.ino_ = static_cast<unsigned long long>(st.st_ino);

  // The segment is zero-filled; constructing the atomics in place makes them objects.
  Header* h = new (base) Header{};
  h->layout_version = kLayoutVersion;
  h->flags = checksum ? kFlagChecksum : 0;
  h->slot_count = static_cast<std::uint32_t>(slots);
  h->header_bytes = static_cast<std::uint32_t>(header_bytes);
  h->slot_bytes = slot_bytes;
  h->slot_stride = stride;
  h->writer_pid = ring.writer_pid_;
  h->generation = ring.generation_;
  h->claimed.store(-1, std::memory_order_relaxed);
  h->writing.store(-1, std::memory_order_relaxed);
  h->heartbeat_ns.store(static_cast<std::int64_t>(now_ns()), std::memory_order_relaxed);
  for (int i = 0; i < slots; ++i) new (slot_at(base, header_bytes, stride, i)) SlotHeader{};
  h->magic.store(kMagic, std::memory_order_release);
  unlink_on_failure.armed = false;
  return ring;
}

std::optional<ShmRing> ShmRing::open(const std::string& name) {
  check_name(name);
  Fd f{shm_open(name.c_str(), O_RDWR, 0)};
  if (f.fd < 0) {
    if (errno == ENOENT) return std::nullopt;
    fail(name, "shm_open", errno);
  }
  struct stat st;
  if (fstat(f.fd, &st) != 0) fail(name, "fstat", errno);
  const std::size_t size = static_cast<std::size_t>(st.st_size);
  if (size == 0) return std::nullopt;  // created, not yet sized
  const std::size_t page = page_bytes();
  const std::size_t probe_bytes = round_up(sizeof(Header), page);
  if (size < probe_bytes) fail(name, "not a splitray ring (" + std::to_string(size) + " bytes)");

  // Read the header through a small mapping first, and map the rest only as far as the
  // segment really goes: nothing in the header is trusted beyond what fstat says.
  void* probe = mmap(nullptr, probe_bytes, PROT_READ, MAP_SHARED, f.fd, 0);
  if (probe == MAP_FAILED) fail(name, "mmap of the header", errno);
  struct Unmap {
    void* p;
    std::size_t n;
    ~Unmap() { munmap(p, n); }
  } unmap_probe{probe, probe_bytes};
  const Header* h = static_cast<const Header*>(probe);
  const std::uint64_t magic = h->magic.load(std::memory_order_acquire);
  if (magic == 0) return std::nullopt;  // the writer is still initialising it
  if (magic != kMagic) fail(name, "not a splitray ring (bad magic)");
  if (h->layout_version != kLayoutVersion)
    fail(name, "ring layout version " + std::to_string(h->layout_version) + ", this build reads " +
                   std::to_string(kLayoutVersion));
  const std::size_t header_bytes = h->header_bytes, stride = h->slot_stride, slot_bytes = h->slot_bytes;
  const std::uint32_t slots = h->slot_count;
  const bool layout_ok = header_bytes >= sizeof(Header) && header_bytes <= kMaxHeaderBytes &&
                         header_bytes % page == 0 && slots >= static_cast<std::uint32_t>(kMinSlots) &&
                         slots <= static_cast<std::uint32_t>(kMaxSlots) && slot_bytes > 0 &&
                         slot_bytes <= kMaxSlotBytes && stride % 64 == 0 &&
                         stride >= sizeof(SlotHeader) + slot_bytes &&
                         stride <= (std::numeric_limits<std::size_t>::max() - header_bytes) / slots;
  if (!layout_ok) fail(name, "corrupt ring header (slot count or sizes)");
  const std::size_t total = header_bytes + stride * slots;
  if (total > size)
    fail(name,
         "ring header says " + std::to_string(total) + " bytes, the segment has " + std::to_string(size));

  void* base = mmap(nullptr, total, PROT_READ, MAP_SHARED, f.fd, 0);
  if (base == MAP_FAILED) fail(name, "mmap of " + std::to_string(total) + " bytes", errno);
  if (mprotect(base, header_bytes, PROT_READ | PROT_WRITE) != 0) {
    const int err = errno;
    munmap(base, total);
    fail(name, "mprotect of the header", err);
  }
  ShmRing ring;
  ring.name_ = name;
  ring.writer_ = false;
  ring.base_ = base;
  ring.mapped_bytes_ = total;
  ring.header_bytes_ = header_bytes;
  ring.slot_stride_ = stride;
  ring.slot_bytes_ = slot_bytes;
  ring.slots_ = static_cast<int>(slots);
  ring.checksum_ = (h->flags & kFlagChecksum) != 0;
  ring.generation_ = h->generation;
  ring.writer_pid_ = static_cast<long>(h->writer_pid);
  ring.dev_ = static_cast<unsigned long long>(st.st_dev);
  ring.ino_ = static_cast<unsigned long long>(st.st_ino);
  return ring;
}

ShmRing::ShmRing(ShmRing&& other) noexcept { *this = std::move(other); }

ShmRing& ShmRing::operator=(ShmRing&& other) noexcept {
  if (this == &other) return *this;
  reset();
  name_ = std::move(other.name_);
  writer_ = other.writer_;
  base_ = std::exchange(other.base_, nullptr);
  mapped_bytes_ = other.mapped_bytes_;
  header_bytes_ = other.header_bytes_;
  slot_stride_ = other.slot_stride_;
  slot_bytes_ = other.slot_bytes_;
  slots_ = other.slots_;
  checksum_ = other.checksum_;
  generation_ = other.generation_;
  writer_pid_ = other.writer_pid_;
  dev_ = other.dev_;
  ino_ = other.ino_;
  next_sequence_ = other.next_sequence_;
  latest_slot_ = other.latest_slot_;
  last_written_slot_ = other.last_written_slot_;
  writing_slot_ = other.writing_slot_;
  writing_bytes_ = other.writing_bytes_;
  claimed_slot_ = std::exchange(other.claimed_slot_, -1);
  checksum_failures_ = other.checksum_failures_;
  return *this;
}

ShmRing::~ShmRing() { reset(); }

void ShmRing::reset() noexcept {
  if (!base_) return;
  if (writer_) {
    // Only our own segment: a writer that replaced ours owns the name now.
    if (names_segment(name_, dev_, ino_) == 1) shm_unlink(name_.c_str());
  } else if (claimed_slot_ >= 0) {
    header_of(base_)->claimed.store(-1, std::memory_order_seq_cst);
  }
  munmap(base_, mapped_bytes_);
  base_ = nullptr;
  claimed_slot_ = -1;
}

void ShmRing::require_writer(const char* what) const {
  if (!base_) throw Error(std::string("shared-memory ring: ") + what + " on an empty (moved-from) ring");
  if (!writer_) fail(name_, std::string(what) + " needs the writer's ring (this one was opened to read)");
}

void ShmRing::require_reader(const char* what) const {
  if (!base_) throw Error(std::string("shared-memory ring: ") + what + " on an empty (moved-from) ring");
  if (writer_) fail(name_, std::string(what) + " needs a reader's ring (this one was created to write)");
}

std::uint64_t ShmRing::latest_sequence() const {
  if (!base_) return 0;
  return header_of(base_)->latest.load(std::memory_order_acquire) >> kSlotBits;
}

std::uint64_t ShmRing::heartbeats() const {
  if (!base_) return 0;
  return header_of(base_)->heartbeat_count.load(std::memory_order_acquire);
}

bool ShmRing::remove_abandoned(const std::string& name) {
  std::optional<ShmRing> old;
  try {
    old = open(name);
  } catch (const Error&) {
    return false;  // not a ring of ours: create() replaces it, or says why not
  }
  if (!old || old->writer_pid_ <= 0) return false;
  if (kill(static_cast<pid_t>(old->writer_pid_), 0) == 0 || errno == EPERM) return false;
  return shm_unlink(name.c_str()) == 0;
}

bool ShmRing::writer_alive(std::chrono::milliseconds stale_after) const {
  if (!base_) return false;
  const std::int64_t beat = header_of(base_)->heartbeat_ns.load(std::memory_order_acquire);
  if (static_cast<std::int64_t>(now_ns()) - beat > std::chrono::duration_cast<std::chrono::nanoseconds>(stale_after).count())
    return false;
  if (writer_pid_ <= 0) return false;
  return kill(static_cast<pid_t>(writer_pid_), 0) == 0 || errno == EPERM;
}

bool ShmRing::replaced() const {
  if (!base_) return true;
  const int same = names_segment(name_, dev_, ino_);
  if (same < 0) fail(name_, "shm_open", -same);
  return same == 0;
}

void ShmRing::heartbeat() {
  require_writer("heartbeat");
  Header* h = header_of(base_);
  h->heartbeat_ns.store(static_cast<std::int64_t>(now_ns()), std::memory_order_relaxed);
  h->heartbeat_count.store(h->heartbeat_count.load(std::memory_order_relaxed) + 1, std::memory_order_release);
}

std::span<std::uint8_t> ShmRing::begin_write(std::size_t bytes) {
  require_writer("begin_write");
  if (bytes > slot_bytes_)
    fail(name_, "a frame of " + std::to_string(bytes) + " bytes does not fit a slot of " +
                    std::to_string(slot_bytes_));
  auto payload = [&](int s) {
    writing_bytes_ = bytes;
    return std::span<std::uint8_t>(
        reinterpret_cast<std::uint8_t*>(slot_at(base_, header_bytes_, slot_stride_, s) + 1), bytes);
  };
  // The slot begun was not claimed when taken: it stays ours.
  if (writing_slot_ >= 0) return payload(writing_slot_);

  Header* h = header_of(base_);
  // Announce the slot, then look at the claim again; the reader stores its claim, then
  // looks at the announcement. With sequentially consistent order at least one of us sees
  // the other: either we see its claim and take another slot, or it sees ours and drops its
  // claim. Only then does the sequence turn odd, so a frame the reader holds never flickers
  // invalid. Each retry needs the reader to claim a stale slot in between: a few suffice.
  for (int attempt = 0; attempt < 4 * kMaxSlots; ++attempt) {
    const int claimed = h->claimed.load(std::memory_order_seq_cst);
    int s = -1;
    for (int i = 1; i <= slots_ && s < 0; ++i) {
      const int c = (last_written_slot_ + i + slots_) % slots_;  // round robin: each slot ages evenly
      if (c != latest_slot_ && c != claimed) s = c;
    }
    h->writing.store(s, std::memory_order_seq_cst);
    if (h->claimed.load(std::memory_order_seq_cst) == s) continue;
    SlotHeader* sh = slot_at(base_, header_bytes_, slot_stride_, s);
    sh->sequence.store(2 * next_sequence_ - 1, std::memory_order_relaxed);
    // The payload's stores stay after the odd sequence (for readers whose claim was lost).
    std::atomic_thread_fence(std::memory_order_release);
    writing_slot_ = s;
    return payload(s);
  }
  h->writing.store(-1, std::memory_order_seq_cst);
  fail(name_, "no free slot: the reader's claim keeps moving (more than one reader?)");
}

void ShmRing::publish(std::size_t bytes) {
  require_writer("publish");
  if (writing_slot_ < 0) fail(name_, "publish without begin_write");
  if (bytes > writing_bytes_)
    fail(name_,
         "publish of " + std::to_string(bytes) + " bytes, begun with " + std::to_string(writing_bytes_));
  const int s = writing_slot_;
  SlotHeader* sh = slot_at(base_, header_bytes_, slot_stride_, s);
  const auto* payload = reinterpret_cast<const std::uint8_t*>(sh + 1);
  sh->size.store(bytes, std::memory_order_relaxed);
  sh->checksum.store(checksum_ ? payload_checksum({payload, bytes}) : 0, std::memory_order_relaxed);
  sh->sequence.store(2 * next_sequence_, std::memory_order_release);
  // Before `latest` names the slot, so a reader that claims it does not see it still taken.
  header_of(base_)->writing.store(-1, std::memory_order_seq_cst);
  header_of(base_)->latest.store((next_sequence_ << kSlotBits) | static_cast<std::uint64_t>(s),
                                std::memory_order_release);
  latest_slot_ = last_written_slot_ = s;
  writing_slot_ = -1;
  ++next_sequence_;
  heartbeat();
}

std::optional<ShmRing::Claim> ShmRing::claim_latest(std::uint64_t newer_than) {
  require_reader("claim_latest");
  Header* h = header_of(base_);
  const int previous = claimed_slot_;
  constexpr int kAttempts = 8;
  for (int attempt = 0; attempt < kAttempts; ++attempt) {
    const std::uint64_t latest = h->latest.load(std::memory_order_acquire);
    const std::uint64_t sequence = latest >> kSlotBits;
    const int s = static_cast<int>(latest & kSlotMask);
    if (sequence == 0 || sequence <= newer_than) break;
    if (s >= slots_) fail(name_, "corrupt ring (latest slot " + std::to_string(s) + ")");
    // Claim, then check the writer has not taken the slot (see begin_write) and that it
    // still holds the frame.
    h->claimed.store(s, std::memory_order_seq_cst);
    claimed_slot_ = s;
    if (h->writing.load(std::memory_order_seq_cst) == s) continue;
    const SlotHeader* sh = slot_at(base_, header_bytes_, slot_stride_, s);
    const std::uint64_t expected = 2 * sequence;
    if (sh->sequence.load(std::memory_order_acquire) != expected) continue;  // overwritten meanwhile
    const std::uint64_t size = sh->size.load(std::memory_order_relaxed);
    const std::uint64_t sum = sh->checksum.load(std::memory_order_relaxed);
    if (size > slot_bytes_) {
      std::atomic_thread_fence(std::memory_order_acquire);
      if (sh->sequence.load(std::memory_order_relaxed) != expected) continue;
      fail(name_, "corrupt ring (a frame of " + std::to_string(size) + " bytes in a slot of " +
                      std::to_string(slot_bytes_) + ")");
    }
    const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(sh + 1), size);
    if (checksum_) {
      const std::uint64_t actual = payload_checksum(bytes);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (sh->sequence.load(std::memory_order_relaxed) != expected) continue;
      if (actual != sum) {
        // The sequence held, so the bytes changed behind it: retrying would find the same.
        ++checksum_failures_;
        break;
      }
    }
    return Claim{bytes, sequence, s};
  }
  // Nothing (new) claimed: put the previous claim back. If the writer took its slot while
  // it was not claimed, still_valid() on the old claim says so.
  if (claimed_slot_ != previous) {
    h->claimed.store(previous, std::memory_order_seq_cst);
    claimed_slot_ = previous;
  }
  return std::nullopt;
}

bool ShmRing::still_valid(const Claim& claim) const {
  if (!base_ || writer_ || claim.slot < 0 || claim.slot >= slots_ || claim.sequence == 0) return false;
  // The caller's reads of the payload stay before the sequence is looked at again.
  std::atomic_thread_fence(std::memory_order_acquire);
  return slot_at(base_, header_bytes_, slot_stride_, claim.slot)->sequence.load(std::memory_order_relaxed) ==
         2 * claim.sequence;
}

void ShmRing::release() {
  require_reader("release");
  if (claimed_slot_ < 0) return;
  header_of(base_)->claimed.store(-1, std::memory_order_seq_cst);
  claimed_slot_ = -1;
}

}  // namespace splitray::protocol
