// A ring of frame slots in POSIX shared memory, one writer and one reader on the same host.
// The precompute node writes a frame into a slot and publishes it; the interact node claims
// the newest published frame and reads it in place (zero copy). Nothing blocks: no locks, no
// waiting; each slot is a seqlock (its sequence is odd while being written) and the reader's
// claim keeps the writer out of the slot it reads.
//
// Writer:  auto ring = ShmRing::create("/splitray-demo", max_frame_bytes, 3);
//          auto span = ring.begin_write(n); ...fill span...; ring.publish(n);
// Reader:  auto ring = ShmRing::open("/splitray-demo");       // nullopt: not there (yet)
//          if (auto c = ring->claim_latest(last_seen)) { use(c->bytes);
//            if (ring->still_valid(*c)) last_seen = c->sequence; else drop what use() made; }
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>

namespace splitray::protocol {

// The checksum of a payload: XXH64 with seed 0. It runs at about memory speed on one core
// (some 0.05 ms per MB, 3 ms for a 60 MB frame) and is paid twice, by the writer in
// publish() and by the reader in claim_latest(); create() can switch it off.
std::uint64_t payload_checksum(std::span<const std::uint8_t> bytes);

// The one writer a ring name may have: an advisory lock beside the ring (the
// shared-memory object NAME.lock, which names the holder's pid), held for the writer's
// life. A second writer of the same name is refused when it starts instead of both
// overwriting one another's ring. Throws Error naming the holder.
class ShmWriterLock {
 public:
  explicit ShmWriterLock(const std::string& ring_name);
  ~ShmWriterLock();
  ShmWriterLock(const ShmWriterLock&) = delete;
  ShmWriterLock& operator=(const ShmWriterLock&) = delete;

 private:
  std::string name_;
  int fd_ = -1;
};

class ShmRing {
 public:
  static constexpr int kMinSlots = 3;  // one the reader holds, the latest, one to write
  static constexpr int kMaxSlots = 64;

  // Throws Error unless `name` is a ring name: a leading '/', no other, at most 250
  // characters (room for the writer's lock beside it). What a command line checks at start.
  static void check_name(const std::string& name);

  // For the writer: creates the segment `name` ("/splitray-demo": see check_name) with `slots` slots of `slot_bytes` payload bytes each, and
  // reserves its memory (so a full /dev/shm is an Error here, not a crash later). A segment
  // of that name left by a crashed writer is unlinked first; a reader still mapping it sees
  // replaced(). The destructor unlinks the name. The segment is the user's own (mode 0600):
  // the reader runs as the same user. `checksum` makes every frame carry the payload's
  // checksum, which claim_latest() verifies. Throws splitray::Error.
  static ShmRing create(const std::string& name, std::size_t slot_bytes, int slots, bool checksum = true);
  // For the reader: nullopt if `name` does not exist or its writer has not finished
  // initialising it (try again later); Error if it exists but is not a ring of this layout.
  static std::optional<ShmRing> open(const std::string& name);
  // For a writer starting up: unlinks the segment `name` if its writer's process is gone
  // (a crashed predecessor's), so that no reader takes it for a live ring meanwhile.
  // Returns whether it did.
  static bool remove_abandoned(const std::string& name);

  ShmRing(ShmRing&& other) noexcept;
  ShmRing& operator=(ShmRing&& other) noexcept;
  ShmRing(const ShmRing&) = delete;
  ShmRing& operator=(const ShmRing&) = delete;
  ~ShmRing();

  const std::string& name() const { return name_; }
  bool is_writer() const { return writer_; }
  int slots() const { return slots_; }
  std::size_t slot_bytes() const { return slot_bytes_; }
  bool checksum() const { return checksum_; }
  // Random per create(): a reader that reopens sees whether it is the same writer's ring.
  // Sequences start again at 1 in a new ring.
  std::uint64_t generation() const { return generation_; }
  long writer_pid() const { return writer_pid_; }
  // The sequence of the latest published frame, 0 if none yet.
  std::uint64_t latest_sequence() const;
  // How often the writer has beaten (heartbeat() and publish() both count).
  std::uint64_t heartbeats() const;
  // True if the writer beat within `stale_after` and its process exists (in this pid
  // namespace: the nodes share a host).
  bool writer_alive(std::chrono::milliseconds stale_after) const;
  // True if the name no longer refers to this mapping's segment (the writer exited, or a
  // restarted writer made a new one): the reader drops this ring and opens the name again.
  bool replaced() const;

  // --- Writer ---
  // A slot's payload to fill with a frame of `bytes` bytes (Error if bytes > slot_bytes()),
  // never the reader's claimed slot nor the latest published one. Calling it again before
  // publish() abandons the frame begun.
  std::span<std::uint8_t> begin_write(std::size_t bytes);
  // Publishes the frame begun with its first `bytes` bytes (at most begin_write's bytes).
  void publish(std::size_t bytes);
  // The sequence number the frame being (or next) written will be published under.
  std::uint64_t next_sequence() const { return next_sequence_; }
  void heartbeat();

  // --- Reader ---
  struct Claim {
    std::span<const std::uint8_t> bytes;  // in the mapping: valid while this ring lives
    std::uint64_t sequence = 0;
    int slot = -1;
  };
  // Claims the newest published frame if its sequence is > newer_than. A new claim replaces
  // the previous one, whose slot the writer may then reuse. nullopt if there is no such
  // frame, if the writer overwrote the candidates a few times in a row (try again), or if a
  // checksum did not match; the previous claim then stays (still_valid() says if it held).
  std::optional<Claim> claim_latest(std::uint64_t newer_than = 0);
  // Whether the claimed frame's slot still holds that frame. The writer never writes into
  // the claimed slot, so this is false only if the claim was lost (released, replaced, or a
  // writer that ignores it); a reader that used the bytes in place calls this afterwards and
  // drops what it made of them if false.
  bool still_valid(const Claim& claim) const;
  // Gives the claimed slot back to the writer.
  void release();
  // Frames whose checksum did not match their bytes although their sequence held.
  std::uint64_t checksum_failures() const { return checksum_failures_; }

 private:
  ShmRing() = default;
  void reset() noexcept;
  void require_writer(const char* what) const;
  void require_reader(const char* what) const;

  std::string name_;
  bool writer_ = false;
  void* base_ = nullptr;  // the mapping: header, then the slots
  std::size_t mapped_bytes_ = 0;
  std::size_t header_bytes_ = 0, slot_stride_ = 0, slot_bytes_ = 0;
  int slots_ = 0;
  bool checksum_ = false;
  std::uint64_t generation_ = 0;
  long writer_pid_ = 0;
  unsigned long long dev_ = 0, ino_ = 0;  // the segment's identity, for replaced()

  // Writer state.
  std::uint64_t next_sequence_ = 1;
  int latest_slot_ = -1, last_written_slot_ = -1, writing_slot_ = -1;
  std::size_t writing_bytes_ = 0;

  // Reader state.
  int claimed_slot_ = -1;
  std::uint64_t checksum_failures_ = 0;
};

}  // namespace splitray::protocol
