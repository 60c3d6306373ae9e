// The shared-memory frame ring, with real segments and real processes: a forked writer
// publishes as fast as it can while this process claims and checks every frame it gets.
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "protocol/shm_ring.h"

namespace splitray::protocol {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// A name no other test, nor a test process running beside this one, uses.
std::string unique_name(const std::string& what) {
  static int counter = 0;
  return "/splitray-shmtest-" + std::to_string(::getpid()) + "-" + what + "-" + std::to_string(counter++);
}

bool shm_exists(const std::string& name) { return std::filesystem::exists("/dev/shm" + name); }

// Removes a segment made by hand when the test ends, however it ends.
struct UnlinkGuard {
  std::string name;
  ~UnlinkGuard() { ::shm_unlink(name.c_str()); }
};

std::vector<std::uint8_t> to_bytes(const std::string& s) { return {s.begin(), s.end()}; }
std::string to_string(std::span<const std::uint8_t> b) { return {b.begin(), b.end()}; }

void write_frame(ShmRing& ring, const std::string& text) {
  auto span = ring.begin_write(text.size());
  std::memcpy(span.data(), text.data(), text.size());
  ring.publish(text.size());
}

// --- Frames whose every byte says which frame it belongs to ---
constexpr std::uint64_t kGolden = 0x9E3779B97F4A7C15ull;  // odd: seq * kGolden differs for every seq

std::uint64_t mix(std::uint64_t x) {
  x += kGolden;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// 1 to max bytes, from the sequence (so a frame's size is checked too).
std::size_t frame_size(std::uint64_t seq, std::size_t max) { return 1 + mix(seq) % max; }

void fill_frame(std::span<std::uint8_t> out, std::uint64_t seq) {
  std::size_t off = 0;
  for (; off + 8 <= out.size(); off += 8) {
    const std::uint64_t v = seq * kGolden ^ off;
    std::memcpy(out.data() + off, &v, 8);
  }
  for (; off < out.size(); ++off) out[off] = static_cast<std::uint8_t>(seq ^ off);
}

bool frame_ok(std::span<const std::uint8_t> in, std::uint64_t seq, std::size_t max) {
  if (in.size() != frame_size(seq, max)) return false;
  std::size_t off = 0;
  for (; off + 8 <= in.size(); off += 8) {
    std::uint64_t v;
    std::memcpy(&v, in.data() + off, 8);
    if (v != (seq * kGolden ^ off)) return false;
  }
  for (; off < in.size(); ++off)
    if (in[off] != static_cast<std::uint8_t>(seq ^ off)) return false;
  return true;
}

// --- A forked child process, killed and reaped when this goes out of scope ---
class Child {
 public:
  // Runs body() in a child process, which exits with its result (3 if it threw).
  template <class Body>
  explicit Child(Body&& body) {
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      int code = 3;
      try {
        code = body();
      } catch (...) {
      }
      ::_exit(code);  // no destructors: the parent's objects are not the child's to clean up
    }
  }
  ~Child() { kill_and_reap(); }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  pid_t pid() const { return pid_; }
  bool running() {
    if (reaped_) return false;
    if (::waitpid(pid_, &status_, WNOHANG) == pid_) reaped_ = true;
    return !reaped_;
  }
  // The exit code, -1 if killed by a signal; waits at most `timeout` (then kills it).
  int wait(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (running() && Clock::now() < deadline) ::usleep(1000);
    kill_and_reap();
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  }
  void kill_and_reap() {
    if (reaped_ || pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status_, 0);
    reaped_ = true;
  }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
  bool reaped_ = false;
};

// A flag in memory shared with forked children (which see the parent's stores).
class SharedFlag {
 public:
  SharedFlag() {
    void* p =
        ::mmap(nullptr, sizeof(std::atomic<bool>), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::runtime_error("mmap failed");
    flag_ = new (p) std::atomic<bool>(false);
  }
  ~SharedFlag() { ::munmap(flag_, sizeof(std::atomic<bool>)); }
  SharedFlag(const SharedFlag&) = delete;
  SharedFlag& operator=(const SharedFlag&) = delete;
  void set() { flag_->store(true, std::memory_order_release); }
  bool is_set() const { return flag_->load(std::memory_order_acquire); }

 private:
  std::atomic<bool>* flag_;
};

// The forked writer of the stress tests: frames of random size as fast as it can, until
// told to stop (or a bound passes, should the parent be gone).
int publish_frames(ShmRing& ring, const SharedFlag& stop) {
  const auto end = Clock::now() + 60s;
  while (!stop.is_set() && Clock::now() < end) {
    const std::uint64_t seq = ring.next_sequence();
    const std::size_t n = frame_size(seq, ring.slot_bytes());
    fill_frame(ring.begin_write(n), seq);
    ring.publish(n);
    ::sched_yield();  // if the reader shares this core, it gets turns too
  }
  return 0;
}

// --- Basics ---

TEST(ShmRing, ChecksumIsXxh64) {
  const auto check = [](const std::string& s) { return payload_checksum(to_bytes(s)); };
  EXPECT_EQ(check(""), 0xEF46DB3751D8E999ull);
  EXPECT_EQ(check("a"), 0xD24EC4F1A98C6E5Bull);
  EXPECT_EQ(check("abc"), 0x44BC2CF5AD770999ull);
  // Every byte counts, in every length class (the 32-byte lanes, the 8-, 4- and 1-byte tails).
  std::vector<std::uint8_t> b(100, 0x5a);
  const std::uint64_t h = payload_checksum(b);
  for (std::size_t i : {0, 31, 32, 63, 90, 97, 99}) {
    b[i] ^= 1;
    EXPECT_NE(payload_checksum(b), h) << i;
    b[i] ^= 1;
  }
}

TEST(ShmRing, NamesAreValidated) {
  for (const std::string& bad :
       std::vector<std::string>{"", "/", "no-slash", "/a/b", "/..", "/" + std::string(300, 'x')}) {
    EXPECT_THROW(ShmRing::create(bad, 64, 3), Error) << bad;
    EXPECT_THROW(ShmRing::open(bad), Error) << bad;
  }
  try {
    ShmRing::create("/a/b", 64, 3);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'/a/b'"), std::string::npos) << e.what();
  }
  const std::string name = unique_name("ok");
  EXPECT_NO_THROW(ShmRing::create(name, 64, 3));
}

TEST(ShmRing, CreateNeedsThreeSlotsAndAPositiveSize) {
  const std::string name = unique_name("sizes");
  EXPECT_THROW(ShmRing::create(name, 64, 2), Error);
  EXPECT_THROW(ShmRing::create(name, 64, ShmRing::kMaxSlots + 1), Error);
  EXPECT_THROW(ShmRing::create(name, 0, 3), Error);
  EXPECT_FALSE(shm_exists(name));
}

TEST(ShmRing, OpenOfAMissingNameIsNullopt) {
  EXPECT_FALSE(ShmRing::open(unique_name("missing")).has_value());
}

TEST(ShmRing, WriteClaimReadBack) {
  const std::string name = unique_name("basic");
  ShmRing writer = ShmRing::create(name, 1024, 3);
  EXPECT_TRUE(writer.is_writer());
  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  EXPECT_FALSE(reader->is_writer());
  EXPECT_EQ(reader->slots(), 3);
  EXPECT_EQ(reader->slot_bytes(), 1024u);
  EXPECT_TRUE(reader->checksum());
  EXPECT_EQ(reader->generation(), writer.generation());
  EXPECT_EQ(reader->writer_pid(), static_cast<long>(::getpid()));
  EXPECT_TRUE(reader->writer_alive(1h));
  EXPECT_FALSE(reader->replaced());

  EXPECT_EQ(reader->latest_sequence(), 0u);
  EXPECT_FALSE(reader->claim_latest(0).has_value());  // nothing published yet

  EXPECT_EQ(writer.next_sequence(), 1u);
  write_frame(writer, "hello");
  EXPECT_EQ(reader->latest_sequence(), 1u);
  auto c = reader->claim_latest(0);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->sequence, 1u);
  EXPECT_EQ(to_string(c->bytes), "hello");
  EXPECT_TRUE(reader->still_valid(*c));
  // An empty frame is a frame too.
  write_frame(writer, "");
  auto empty = reader->claim_latest(c->sequence);
  ASSERT_TRUE(empty.has_value());
  EXPECT_EQ(empty->sequence, 2u);
  EXPECT_TRUE(empty->bytes.empty());
  reader->release();

  const std::uint64_t beats = reader->heartbeats();
  writer.heartbeat();
  EXPECT_EQ(reader->heartbeats(), beats + 1);
}

TEST(ShmRing, SequencesAndNewerThan) {
  const std::string name = unique_name("order");
  ShmRing writer = ShmRing::create(name, 64, 4);
  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  for (int i = 1; i <= 5; ++i) write_frame(writer, "frame " + std::to_string(i));

  auto c = reader->claim_latest(0);  // the newest, not the oldest unread
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->sequence, 5u);
  EXPECT_EQ(to_string(c->bytes), "frame 5");
  EXPECT_FALSE(reader->claim_latest(5).has_value());
  EXPECT_FALSE(reader->claim_latest(9).has_value());
  EXPECT_TRUE(reader->still_valid(*c));  // nothing newer: the claim stays

  write_frame(writer, "frame 6");
  auto d = reader->claim_latest(3);
  ASSERT_TRUE(d.has_value());
  EXPECT_EQ(d->sequence, 6u);
  EXPECT_EQ(to_string(d->bytes), "frame 6");

  std::uint64_t last = d->sequence;
  for (int i = 7; i <= 40; ++i) {
    write_frame(writer, "frame " + std::to_string(i));
    auto e = reader->claim_latest(last);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->sequence, last + 1);
    EXPECT_EQ(to_string(e->bytes), "frame " + std::to_string(i));
    last = e->sequence;
  }
}

TEST(ShmRing, TheClaimedSlotIsNeverWrittenInto) {
  const std::string name = unique_name("claimed");
  ShmRing writer = ShmRing::create(name, 64, 3);
  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  write_frame(writer, "kept");
  auto c = reader->claim_latest(0);
  ASSERT_TRUE(c.has_value());
  for (int i = 0; i < 100; ++i) write_frame(writer, "newer " + std::to_string(i));
  EXPECT_TRUE(reader->still_valid(*c));
  EXPECT_EQ(to_string(c->bytes), "kept");

  // Once released, the writer reuses the slot and still_valid() says so.
  reader->release();
  for (int i = 0; i < 3; ++i) write_frame(writer, "reuse " + std::to_string(i));
  EXPECT_FALSE(reader->still_valid(*c));
  EXPECT_NE(to_string(c->bytes), "kept");
}

TEST(ShmRing, ChecksumCatchesBytesChangedBehindTheSequence) {
  for (const bool checksum : {true, false}) {
    const std::string name = unique_name("sum");
    ShmRing writer = ShmRing::create(name, 64, 3, checksum);
    auto reader = ShmRing::open(name);
    ASSERT_TRUE(reader.has_value());
    EXPECT_EQ(reader->checksum(), checksum);
    auto span = writer.begin_write(5);
    std::memcpy(span.data(), "hello", 5);
    writer.publish(5);
    span[0] = 'j';  // a broken writer scribbles on a published frame
    auto c = reader->claim_latest(0);
    EXPECT_EQ(c.has_value(), !checksum);
    EXPECT_EQ(reader->checksum_failures(), checksum ? 1u : 0u);
  }
}

TEST(ShmRing, FramesLargerThanASlotAreErrors) {
  const std::string name = unique_name("large");
  ShmRing writer = ShmRing::create(name, 100, 3);
  EXPECT_THROW(writer.publish(1), Error);  // nothing begun
  EXPECT_THROW(writer.begin_write(101), Error);
  EXPECT_EQ(writer.begin_write(100).size(), 100u);
  EXPECT_THROW(writer.publish(101), Error);
  auto span = writer.begin_write(10);  // begun again: the same frame, smaller
  EXPECT_EQ(span.size(), 10u);
  EXPECT_THROW(writer.publish(11), Error);
  std::memset(span.data(), 'x', 10);
  writer.publish(10);
  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  auto c = reader->claim_latest(0);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(to_string(c->bytes), std::string(10, 'x'));
  // Each side's calls are its own.
  EXPECT_THROW(reader->begin_write(1), Error);
  EXPECT_THROW(writer.claim_latest(0), Error);
}

TEST(ShmRing, OpenOfASegmentThatIsNotARingIsAnError) {
  const std::string name = unique_name("garbage");
  UnlinkGuard guard{name};
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  ASSERT_GE(fd, 0) << std::strerror(errno);
  // Created but not sized yet: a writer in the middle of create().
  EXPECT_FALSE(ShmRing::open(name).has_value());
  // Sized but zero: the same, a writer that has not finished its header.
  ASSERT_EQ(::ftruncate(fd, 8192), 0);
  EXPECT_FALSE(ShmRing::open(name).has_value());

  std::mt19937_64 rng(7);
  std::vector<std::uint8_t> junk(8192);
  for (auto& b : junk) b = static_cast<std::uint8_t>(rng() | 1);
  ASSERT_EQ(::pwrite(fd, junk.data(), junk.size(), 0), static_cast<ssize_t>(junk.size()));
  try {
    ShmRing::open(name);
    FAIL() << "a segment of random bytes opened as a ring";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(name), std::string::npos) << what;
    EXPECT_NE(what.find("not a splitray ring"), std::string::npos) << what;
  }
  // Too small to hold a header at all.
  ASSERT_EQ(::ftruncate(fd, 100), 0);
  EXPECT_THROW(ShmRing::open(name), Error);
  ::close(fd);

  // A crashed writer's leftover of that name is replaced by create().
  ShmRing writer = ShmRing::create(name, 64, 3);
  write_frame(writer, "fresh");
  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  auto c = reader->claim_latest(0);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(to_string(c->bytes), "fresh");
}

TEST(ShmRing, HeaderSizesBeyondTheSegmentAreAnError) {
  const std::string name = unique_name("short");
  ShmRing writer = ShmRing::create(name, 1 << 16, 3);
  {
    // Cut the segment short under the header's feet: the header is now a lie.
    const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::ftruncate(fd, 8192), 0);
    ::close(fd);
  }
  try {
    ShmRing::open(name);
    FAIL() << "opened a ring whose slots lie beyond its segment";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the segment has 8192"), std::string::npos) << e.what();
  }
}

// --- Writer restarts and liveness ---

TEST(ShmRing, AReaderSeesTheWriterRestart) {
  const std::string name = unique_name("restart");
  auto first = std::make_optional(ShmRing::create(name, 64, 3));
  write_frame(*first, "one");
  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  EXPECT_FALSE(reader->replaced());
  first.reset();  // the writer exits: the name goes, this mapping stays readable
  EXPECT_TRUE(reader->replaced());
  EXPECT_FALSE(ShmRing::open(name).has_value());
  auto c = reader->claim_latest(0);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(to_string(c->bytes), "one");

  ShmRing second = ShmRing::create(name, 128, 4);
  EXPECT_TRUE(reader->replaced());
  auto again = ShmRing::open(name);
  ASSERT_TRUE(again.has_value());
  EXPECT_FALSE(again->replaced());
  EXPECT_NE(again->generation(), reader->generation());
  EXPECT_EQ(again->slot_bytes(), 128u);
  EXPECT_EQ(again->latest_sequence(), 0u);  // sequences start again
  write_frame(second, "two");
  auto d = again->claim_latest(0);
  ASSERT_TRUE(d.has_value());
  EXPECT_EQ(d->sequence, 1u);
  EXPECT_EQ(to_string(d->bytes), "two");
}

TEST(ShmRing, ACrashedWriterIsSeenAndReplaced) {
  const std::string name = unique_name("crash");
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  Child child([&] {
    ShmRing ring = ShmRing::create(name, 64, 3);
    write_frame(ring, "before the crash");
    if (::write(ready[1], "x", 1) != 1) return 4;
    for (;;) ::pause();  // until killed: a crash leaves the segment behind
  });
  ::close(ready[1]);
  pollfd p{ready[0], POLLIN, 0};
  const bool signalled = ::poll(&p, 1, 20000) == 1;
  ::close(ready[0]);
  ASSERT_TRUE(signalled) << "the writer child did not start";

  auto reader = ShmRing::open(name);
  ASSERT_TRUE(reader.has_value());
  EXPECT_EQ(reader->writer_pid(), static_cast<long>(child.pid()));
  EXPECT_TRUE(reader->writer_alive(1h));
  auto c = reader->claim_latest(0);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(to_string(c->bytes), "before the crash");

  child.kill_and_reap();
  EXPECT_FALSE(reader->writer_alive(1h));  // its heartbeat is recent, but the process is gone
  EXPECT_TRUE(shm_exists(name));
  EXPECT_FALSE(reader->replaced());
  EXPECT_TRUE(reader->still_valid(*c));

  ShmRing writer = ShmRing::create(name, 64, 3);  // the restarted writer
  EXPECT_TRUE(reader->replaced());
  auto again = ShmRing::open(name);
  ASSERT_TRUE(again.has_value());
  EXPECT_TRUE(again->writer_alive(1h));
  EXPECT_NE(again->generation(), reader->generation());
}

TEST(ShmRing, TheWriterRemovesTheNameAndOnlyItsOwn) {
  const std::string name = unique_name("cleanup");
  {
    ShmRing writer = ShmRing::create(name, 4096, 3);
    EXPECT_TRUE(shm_exists(name));
    {
      ShmRing moved = std::move(writer);
      EXPECT_TRUE(shm_exists(name));
      ShmRing other = ShmRing::create(unique_name("cleanup-other"), 64, 3);
      other = std::move(moved);  // `other`'s own segment goes, `moved`'s stays
      EXPECT_TRUE(shm_exists(name));
      write_frame(other, "still here");
      auto reader = ShmRing::open(name);
      ASSERT_TRUE(reader.has_value());
      auto c = reader->claim_latest(0);
      ASSERT_TRUE(c.has_value());
      EXPECT_EQ(to_string(c->bytes), "still here");
    }
    EXPECT_FALSE(shm_exists(name));
  }
  EXPECT_FALSE(shm_exists(name));

  // A writer whose name was taken over leaves the newcomer's segment alone.
  std::optional<ShmRing> old_writer = ShmRing::create(name, 64, 3);
  ShmRing new_writer = ShmRing::create(name, 64, 3);
  old_writer.reset();
  EXPECT_TRUE(shm_exists(name));
  EXPECT_TRUE(ShmRing::open(name).has_value());
}

// --- Torn frames, with a writer in another process ---

struct StressCounts {
  std::uint64_t checked = 0;        // frames claimed and compared with their sequence
  std::uint64_t inconsistent = 0;   // frames whose bytes were not their sequence's
  std::uint64_t invalidated = 0;    // frames still_valid() rejected
  std::uint64_t torn_accepted = 0;  // inconsistent yet still_valid(): must never happen
  std::uint64_t max_sequence = 0;
};

// Claims frames as fast as it can while a forked writer publishes, for `run_for` and at
// least `min_frames` frames (a busy machine gives the two processes fewer turns side by
// side), at most 20 s. With `lose_claims`, each claim is released before the bytes are
// read (as if it was lost), and every other frame is read only after the writer has gone
// round the ring.
StressCounts stress(bool checksum, bool lose_claims, std::chrono::milliseconds run_for,
                    std::uint64_t min_frames) {
  const std::string name = unique_name("stress");
  constexpr std::size_t kSlotBytes = 256 << 10;
  ShmRing writer = ShmRing::create(name, kSlotBytes, 3, checksum);
  auto reader = ShmRing::open(name);
  EXPECT_TRUE(reader.has_value());
  if (!reader) return {};
  SharedFlag stop;
  Child child([&] { return publish_frames(writer, stop); });

  StressCounts n;
  std::uint64_t last = 0;
  const auto start = Clock::now(), give_up = start + 20s;
  const auto enough = [&] { return Clock::now() - start >= run_for && n.checked >= min_frames; };
  while (child.running() && !enough() && Clock::now() < give_up) {
    auto c = reader->claim_latest(last);
    if (!c) {
      ::sched_yield();  // nothing new: let the writer run if it shares this core
      continue;
    }
    if (c->sequence <= last) ADD_FAILURE() << "claimed " << c->sequence << " after " << last;
    last = c->sequence;
    if (lose_claims) {
      reader->release();
      if (n.checked % 2 == 0) {
        // Round robin over 3 slots: this slot is rewritten by sequence + 3.
        while (reader->latest_sequence() < c->sequence + 3 && child.running() && Clock::now() < give_up)
          ::sched_yield();
      }
    }
    const bool ok = frame_ok(c->bytes, c->sequence, kSlotBytes);
    const bool valid = reader->still_valid(*c);
    ++n.checked;
    n.inconsistent += !ok;
    n.invalidated += !valid;
    n.torn_accepted += !ok && valid;
  }
  reader->release();
  stop.set();
  EXPECT_EQ(child.wait(10s), 0) << "the writer child failed";
  EXPECT_EQ(reader->checksum_failures(), 0u);
  n.max_sequence = last;
  std::printf("[ counts   ] %s, checksum %s: %llu frames checked of %llu published, %llu inconsistent, "
              "%llu rejected by still_valid, %llu torn accepted\n",
              lose_claims ? "lost claims" : "claimed", checksum ? "on" : "off",
              static_cast<unsigned long long>(n.checked), static_cast<unsigned long long>(n.max_sequence),
              static_cast<unsigned long long>(n.inconsistent), static_cast<unsigned long long>(n.invalidated),
              static_cast<unsigned long long>(n.torn_accepted));
  return n;
}

TEST(ShmRing, ClaimedFramesAreNeverTorn) {
  // Without the checksum the claim and the seqlock alone must keep frames whole.
  const StressCounts n = stress(/*checksum=*/false, /*lose_claims=*/false, 1500ms, 2000);
  EXPECT_GE(n.checked, 2000u);
  EXPECT_EQ(n.inconsistent, 0u);
  EXPECT_EQ(n.invalidated, 0u);  // the writer kept out of every claimed slot
  EXPECT_EQ(n.torn_accepted, 0u);
}

TEST(ShmRing, ClaimedFramesAreNeverTornWithChecksums) {
  const StressCounts n = stress(/*checksum=*/true, /*lose_claims=*/false, 500ms, 1000);
  EXPECT_GE(n.checked, 1000u);
  EXPECT_EQ(n.inconsistent, 0u);
  EXPECT_EQ(n.invalidated, 0u);
  EXPECT_EQ(n.torn_accepted, 0u);
}

TEST(ShmRing, StillValidCatchesOverwritesOfALostClaim) {
  const StressCounts n = stress(/*checksum=*/false, /*lose_claims=*/true, 1000ms, 2000);
  EXPECT_GE(n.checked, 2000u);
  EXPECT_GT(n.inconsistent, 0u);  // half the frames were read after the writer reused the slot
  EXPECT_GE(n.invalidated, n.inconsistent);
  EXPECT_EQ(n.torn_accepted, 0u);
}

}  // namespace
}  // namespace splitray::protocol
