// The interact node's side of the two-process mode: it owns the view state and sends it
// whole to the precompute node whenever what R's G-buffers depend on changes (camera,
// size, depth, selection, transforms of R), grants one frame of credit at a time, and
// takes the frames that come back. Never blocks: poll() waits at most what it is given.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <iosfwd>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/scene.h"
#include "protocol/messages.h"
#include "protocol/peer.h"
#include "protocol/shm_ring.h"
#include "protocol/transport.h"

namespace splitray {

namespace protocol {
class DealerLink;
struct CurveClient;
}  // namespace protocol

struct RemoteFrame {
  std::shared_ptr<const GBuffer> gbuffer;  // its state filled in from the ViewState sent
  protocol::Transport via = protocol::Transport::Tcp;  // Tcp, Ipc or Shm
  std::uint64_t state_version = 0;
  float compute_ms = 0.0f;
  std::uint64_t sent_ns = 0;               // the precompute node's steady clock
  bool candidate = false;                  // a speculative precompute (a hinted selection)
};

// Candidate frames kept, newest first: what one Hints names at most, and the memory bound
// of speculation here (each a G-buffer of the view: about 22 MB at 1280x720, depth 1, as
// bench/handoff_bench measures it).
inline constexpr std::size_t kCandidatesKept = 4;

struct RemoteCounters {
  std::uint64_t received = 0, dropped_invalid = 0, frames = 0, frames_stale = 0, torn = 0, states_sent = 0;
  // A view served in row bands: G-buffers assembled of its bands' frames, and how long
  // the latest assembly took.
  std::uint64_t assembled = 0;
  double assemble_ms = 0.0;
  std::uint64_t passes = 0, passes_stale = 0;  // refinement passes received, and of those for an old rest
  std::uint64_t hints_sent = 0;
  std::uint64_t candidates = 0, candidates_stale = 0;  // candidate frames received, and of those for old hints
  std::uint64_t candidates_used = 0;                   // selection changes served by one at once

  // Adds the counts of `o` (another link's: a band's of a view); the assembly time stays.
  RemoteCounters& operator+=(const RemoteCounters& o) {
    received += o.received;
    dropped_invalid += o.dropped_invalid;
    frames += o.frames;
    frames_stale += o.frames_stale;
    torn += o.torn;
    states_sent += o.states_sent;
    assembled += o.assembled;
    passes += o.passes;
    passes_stale += o.passes_stale;
    hints_sent += o.hints_sent;
    candidates += o.candidates;
    candidates_stale += o.candidates_stale;
    candidates_used += o.candidates_used;
    return *this;
  }
};

// With several precompute nodes (row bands, docs/walls.md), one RemoteSource per node
// asks it for a band of the view's tile rows, and the RemoteSource of the view assembles
// each state's G-buffer of its bands' frames (core/row_bands.h): what current() and
// newest_earlier() give is then the whole view's, exactly as one node's would be.
class RemoteSource {
 public:
  // With `curve`, the link is authenticated and encrypted.
  RemoteSource(const Scene& scene, const std::string& endpoint, const std::string& shm_name, std::ostream& log,
               const protocol::CurveClient* curve = nullptr);
  // The view in row bands, one a node at `endpoints` (two or more), top first. No shared
  // memory, no hints: a candidate or a ring serves a whole view from one node.
  RemoteSource(const Scene& scene, const std::vector<std::string>& endpoints, std::ostream& log,
               const protocol::CurveClient* curve = nullptr);
  ~RemoteSource();

  // Sends the state (a new version) if it differs from the last one sent. `navigation`: asked
  // while the camera moves (to be warped from); the first state without it cancels the
  // precompute of one with it still in flight.
  void set_state(const Camera& camera, int width, int height, int depth, const std::vector<ObjectId>& selection,
                 bool navigation = false);
  std::uint64_t version() const { return version_; }

  // The view rests in the current state with the scene's transforms as they are now:
  // asks the precompute node for refinement passes 1 .. samples-1 (once per rest).
  void rest(std::uint32_t samples);
  // The rest is over (something changed): its passes are no longer wanted.
  void end_rest();
  // Refinement pass `sample` of the current rest, if it has arrived.
  const Image* pass(std::uint32_t sample) const;

  // The selections likely next, newest first (at most kCandidatesKept; the current one
  // and empty ones left out), for the current state with the scene's transforms as they
  // are now: the precompute node computes their G-buffers while it has nothing else to
  // do. Sent when they or the state differ from the last hints sent.
  void hint(std::vector<std::vector<ObjectId>> candidates);
  // --no-hints: hint() sends nothing.
  void set_hints(bool on) { hints_on_ = on; }


  // Reads what has arrived, waiting at most `wait` for the first message.
  void poll(std::chrono::milliseconds wait);
  // The newest frame for the current version, if one has arrived.
  const RemoteFrame* current() const;
  // The newest frame that arrived for an earlier version since the current one's last
  // frame (the camera moved on meanwhile), if any: what to warp until current() comes.
  const RemoteFrame* newest_earlier() const;
  // Whether the frame in use is still intact (a frame read in place from shared memory
  // may have been overwritten by a writer that lost track of the claim).
  bool still_valid(const RemoteFrame& frame) const;
  // Drops the current frame (it contradicted the scene), logging why once.
  void reject_current(const std::string& why);
  // Heard from the precompute node within the last second.
  bool connected() const;
  // The precompute nodes serving the view in row bands; 0: one node, the whole view.
  std::size_t bands() const { return bands_.size(); }
  // Tcp or Ipc: the link's kind.
  protocol::Transport link_kind() const { return link_kind_; }
  const RemoteCounters& counters() const { return counters_; }
  // From sending a state to its frame arriving (a moving average, ms, for G-buffers of
  // `pixels` pixels, else of the nearest size measured; 0 until measured): how late a
  // G-buffer asked for now will come.
  double latency_ms(std::size_t pixels) const;
  // The precompute node's counters, as it last sent them (once a second).
  const std::optional<protocol::Stats>& peer_stats() const { return peer_stats_; }

 private:
  void send_hello(std::chrono::steady_clock::time_point now);
  void send_state();
  // Keeps state_ for the frames that will name it, and sends it.
  void remember_and_send_state();
  void send_rest();
  void send_hints();
  // A candidate frame that arrived: kept if its hints and state are known.
  void take_candidate(const protocol::FrameMsg& frame, protocol::Transport via);
  // A kept candidate that serves the current state exactly becomes current().
  void use_candidate();
  void handle(std::span<const std::uint8_t> bytes, std::shared_ptr<const void> owner,
              protocol::Transport via);
  void poll_ring();
  // Row bands: the bands are asked for the view's newest state once every band's frame of
  // the state asked for before has come (or kPeerSilence has passed: a node is gone), so
  // that all compute the same states, as one node would; each such round's G-buffer is
  // assembled once its frames are all there.
  void start_round();
  void assemble_bands_of();
  std::optional<RemoteFrame> assembled(const std::vector<const RemoteFrame*>& parts);

  const Scene& scene_;
  std::ostream& log_;
  protocol::Limits limits_;
  // Layer memory for decoded frames, reused once the frames that held it are let go.
  // (The frame in use, the newest earlier one, one arriving, and the candidates kept.)
  std::array<std::shared_ptr<GBufferLayers>, 3 + kCandidatesKept> layer_pool_;
  std::unique_ptr<protocol::DealerLink> link_;
  protocol::Transport link_kind_;
  std::string shm_name_;
  std::shared_ptr<protocol::ShmRing> ring_;  // frames read from it keep it mapped
  std::uint64_t ring_seen_ = 0;               // the newest ring sequence taken
  std::optional<protocol::ShmRing::Claim> claim_;  // the slot of the frame in use

  protocol::ViewStateMsg state_;          // the current state (version_)
  std::deque<protocol::ViewStateMsg> sent_;  // recent states, for the frames that name them
  std::deque<std::chrono::steady_clock::time_point> sent_at_;  // when each was sent
  std::map<std::size_t, double> latency_;  // by the G-buffer's pixels
  std::chrono::steady_clock::time_point opened_at_;  // when the session last opened
  std::uint64_t version_ = 0;
  bool has_state_ = false;  // set_state() has been called
  protocol::PeerSession session_;  // with the precompute node: open once it answered our hello
  protocol::Heartbeats beats_;
  std::string endpoint_;
  std::optional<RemoteFrame> current_, newest_;
  protocol::RestMsg rest_;                           // the newest rest (samples 0: none)
  std::map<std::uint32_t, protocol::PassMsg> passes_;  // the current rest's passes, by sample
  bool hints_on_ = true;
  protocol::HintsMsg hints_;                         // the newest hints (serial 0: none yet)
  std::deque<protocol::HintsMsg> hints_sent_;        // recent hints, for the candidates that name them
  std::deque<RemoteFrame> candidates_;               // newest first, at most kCandidatesKept
  RemoteCounters counters_;
  std::optional<protocol::Stats> peer_stats_;
  protocol::SaidOnce said_;

  // Row bands: a source's band (the whole view where bands_ is empty); the bands' sources;
  // and the round in flight: the view's state version asked for, the version each band's
  // source gave it, the bands' frames of it come so far, and whether it was assembled.
  TileRows rows_;
  std::vector<std::unique_ptr<RemoteSource>> bands_;
  struct Round {
    std::uint64_t version = 0;
    std::vector<std::uint64_t> versions;
    std::vector<std::shared_ptr<const GBuffer>> frames;
    std::chrono::steady_clock::time_point started;
    std::uint64_t assembled = 0;
  } round_;
  // The memory of assembled G-buffers (the current, the newest earlier, and the one in use).
  std::array<std::shared_ptr<GBuffer>, 3> assembly_pool_;
};

// What connect_remote takes from the command line (the app fills it in from its options).
struct RemoteConfig {
  std::string connect;       // --connect: the precompute node's endpoint, or several (EP1,EP2: row bands); empty: none
  std::string shm;           // --shm: read its frames from this shared-memory ring
  std::string curve_keys;    // --curve-keys: this node's key pair
  std::string curve_server;  // --curve-server: the precompute node's public key file
  bool hints = true;         // --no-hints: false
};

// --connect's endpoints: one, or several separated by commas (a view in row bands, one
// precompute node a band, top first). Empty ones are an error (throws splitray::Error).
std::vector<std::string> split_endpoints(const std::string& connect);

// The precompute node's link as `config` says, or null without a connect endpoint. Throws
// splitray::Error, in one line, on a bad ring name or key files that cannot be read.
std::unique_ptr<RemoteSource> connect_remote(const RemoteConfig& config, const Scene& scene,
                                             std::ostream& log);

}  // namespace splitray
