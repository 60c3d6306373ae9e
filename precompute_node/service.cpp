#include "precompute_node/service.h"

#include <algorithm>
#include <chrono>
#include <charconv>
#include <cstring>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <set>
#include <thread>
#include <vector>

#include <tbb/global_control.h>

#include "core/clock.h"
#include "core/error.h"
#include "core/precompute.h"
#include "core/scene_builders.h"
#include "protocol/peer.h"
#include "protocol/shm_ring.h"
#include "core/tracer.h"
#include "protocol/zmq_link.h"

namespace splitray {

namespace {

using Clock = std::chrono::steady_clock;

// How often the service looks at the link while it traces work that a message can cancel
// (a navigation state's precompute, a refinement pass: listening_while).
constexpr std::chrono::milliseconds kListenStep{1};

// The most memory the G-buffers (and their encoded frames) of one view state may take.
constexpr std::size_t kMaxStateBytes = std::size_t{4} << 30;

// What a candidate G-buffer was computed for: a state's views and depth, every object's
// transform and the selection. Equal keys, equal G-buffers.
struct CandidateKey {
  std::uint64_t state_version = 0;
  std::vector<glm::mat4> transforms;
  std::vector<ObjectId> selection;

  bool operator==(const CandidateKey&) const = default;
};
// Candidates remembered per peer as computed (their keys only: the G-buffers went to the
// interact node, which keeps as many, interact_node/remote.h).
constexpr std::size_t kCandidatesRemembered = 8;

// A frame ready to go: its encoded bytes, and a serial that grows with every new one.
struct Ready {
  std::uint64_t serial = 0;
  std::uint64_t state_version = 0;
  std::vector<std::uint8_t> bytes;
};

// An interact node, the state it asked for and the frames computed for it. Each peer's
// views are its own (every view of a projection wall is a peer), computed in turn.
struct Peer {
  explicit Peer(Clock::time_point now) : session(now) {}

  protocol::PeerSession session;  // open once it said hello; its credit
  std::uint64_t last_state = 0;  // version of the last state it sent
  std::optional<protocol::ViewStateMsg> state;
  std::uint64_t state_serial = 0, computed_serial = 0;
  std::map<std::uint32_t, std::shared_ptr<GBuffer>> recycle;  // view -> its last G-buffer's memory
  std::map<std::uint32_t, Ready> ready;                       // view -> its newest frame
  std::map<std::uint32_t, std::uint64_t> sent;                // view -> ready-frame serial sent to it
  // The view rests (a Rest): refinement passes from next_sample on, one pass of every view
  // at a time, each sent before the next is traced.
  std::optional<protocol::RestMsg> rest;
  std::uint32_t next_sample = 1;
  std::deque<std::vector<std::uint8_t>> passes;  // encoded, waiting for credit
  // Speculative precomputes (a Hints): its candidates from next_candidate on, one at a
  // time, each sent before the next is computed. What was computed lately is remembered,
  // so that hints repeated (the pointer back on an object) cost nothing.
  std::optional<protocol::HintsMsg> hints;
  std::size_t next_candidate = 0;
  std::optional<std::vector<std::uint8_t>> candidate;  // encoded, waiting for credit
  std::shared_ptr<GBuffer> candidate_recycle;           // the last candidate's memory
  std::deque<CandidateKey> computed;                   // the last kCandidatesRemembered

  bool work_waiting() const { return state && state_serial != computed_serial; }
  bool candidate_waiting() const {
    return hints && state && !work_waiting() && hints->state_version == state->version && !candidate &&
           next_candidate < hints->candidates.size();
  }
  bool refinement_waiting() const {
    return rest && state && !work_waiting() && state->version == rest->state_version && passes.empty() &&
           next_sample < rest->samples;
  }
};

class Service {
 public:
  Service(const PrecomputeOptions& o, std::ostream& log)
      : options_(o), log_(log),
        ring_lock_(o.shm.empty() ? nullptr : std::make_unique<protocol::ShmWriterLock>(o.shm)),
        desc_(load_scene(o.scene, o.look)), scene_(desc_), curve_(curve_of(o)),
        link_(o.listen, o.allow_remote, curve_ ? &*curve_ : nullptr,
              [this](const std::string& why) { log_ << "precompute_node: " << why << std::endl; }) {
    limits_ = protocol::limits_for(desc_);
    for (const std::string& w : desc_.warnings) log_ << "precompute_node: warning: " << w << std::endl;
    if (!o.shm.empty() && protocol::ShmRing::remove_abandoned(o.shm))
      log_ << "precompute_node: removed the ring " << o.shm << " that a stopped precompute node left" << std::endl;
    // What was bound, not what was asked for: the port that :0 or :* got.
    log_ << "precompute_node: listening on " << link_.endpoint()
         << (o.shm.empty() ? "" : ", frames into shared memory " + o.shm) << std::endl;
  }

  void run(const std::atomic<bool>& stop) {
    while (!stop.load()) {
      receive(std::chrono::milliseconds(work_waiting() || candidate_waiting() || refinement_waiting() ? 0 : 10));
      keep_alive();
      // A frame that waited for credit goes as soon as the credit came, before the next
      // compute would replace it unseen.
      deliver();
      compute();
      // The credit for the frame just computed most often came while it was computed:
      // read before delivering, or the frame would wait a whole compute for it and be
      // replaced by the next one unseen.
      receive(std::chrono::milliseconds(0));
      deliver();
    }
    log_refusal_counts();
    log_ << "precompute_node: stopped (" << frames_computed_ << " frames computed, " << candidates_computed_
         << " candidates, " << passes_computed_ << " refinement passes, " << cancelled_
         << " navigation frames cancelled by a stop, " << cancelled_passes_ << " passes cancelled by a move, "
         << dropped_ << " messages dropped)"
         << std::endl;
  }

 private:
  bool work_waiting() const {
    return std::any_of(peers_.begin(), peers_.end(), [](const auto& p) { return p.second.work_waiting(); });
  }
  bool refinement_waiting() const {
    return std::any_of(peers_.begin(), peers_.end(), [](const auto& p) { return p.second.refinement_waiting(); });
  }
  bool candidate_waiting() const {
    return std::any_of(peers_.begin(), peers_.end(), [](const auto& p) { return p.second.candidate_waiting(); });
  }

  // A refused peer usually tries again at once (its hello every kHelloRepeat): the first refusal
  // of a peer and kind is logged, the rest counted, and the count logged when the peer
  // has been quiet for a while, and at the stop.
  void refuse(const std::string& peer, const std::string& kind, const std::string& why) {
    Refusals& r = refusals_[{peer, kind}];
    r.last = Clock::now();
    if (r.count++ == 0) log_ << "precompute_node: refused a peer: " << why << std::endl;
    r.why = why;
  }
  void log_refusal_counts(Clock::duration quiet_for = Clock::duration::zero()) {
    const auto now = Clock::now();
    for (auto it = refusals_.begin(); it != refusals_.end();) {
      if (now - it->second.last < quiet_for) {
        ++it;
        continue;
      }
      if (it->second.count > 1)
        log_ << "precompute_node: refused the same peer " << it->second.count - 1 << " more times ("
             << it->first.second << "): " << it->second.why << std::endl;
      it = refusals_.erase(it);
    }
  }

  // A view state is served only if its frames can reach the peer and its G-buffers fit in
  // memory: checked when it arrives, before any work. Empty if it may be served.
  std::string state_refusal(const protocol::ViewStateMsg& s) const {
    const int lights = static_cast<int>(desc_.lights.size());
    for (const auto& view : s.views) {
      const std::size_t frame = protocol::frame_bytes(view.width, view.rows.pixel_rows(view.height), s.depth, lights);
      if (frame > limits_.max_message_bytes)
        return "a view of " + std::to_string(view.width) + "x" + std::to_string(view.height) + " at depth " +
               std::to_string(s.depth) + " makes frames of " + std::to_string(frame >> 20) + " MiB, more than the " +
               std::to_string(limits_.max_message_bytes >> 20) +
               " MiB a message may hold; not precomputed (a smaller size or depth is)";
    }
    // The G-buffers and their encoded frames: the state's views must fit the budget.
    std::size_t bytes = 0;
    for (const auto& view : s.views)
      bytes += static_cast<std::size_t>(view.width) * view.rows.pixel_rows(view.height) * gbuffer_bytes_per_pixel(s.depth) * 2;
    if (bytes > kMaxStateBytes)
      return "its views need about " + std::to_string(bytes >> 20) + " MiB, more than the " +
             std::to_string(kMaxStateBytes >> 20) + " MiB a precompute node holds";
    return {};
  }

  void receive(std::chrono::milliseconds first_wait) {
    // What came while cancellable work was traced (listening_while), first, in order.
    for (; !held_back_.empty(); held_back_.pop_front()) handle(held_back_.front());
    for (int i = 0; i < 256; ++i) {
      auto r = link_.receive(i == 0 ? first_wait : std::chrono::milliseconds(0));
      if (!r) return;
      handle(*r);
    }
  }

  void handle(const protocol::Received& r) {
    ++received_;
    const auto now = Clock::now();
    Peer& peer = peers_.try_emplace(r.peer, now).first->second;
    const bool known = peer.session.is_open();
    peer.session.heard(now);
    protocol::Message msg;
    try {
      msg = protocol::decode(r.bytes, limits_, r.owner);
    } catch (const protocol::DecodeError& e) {
      ++dropped_;
      said_.dropped(e);
      if (e.kind() == protocol::DecodeError::Kind::WrongVersion || e.kind() == protocol::DecodeError::Kind::WrongScene) {
        refuse(r.peer, protocol::kind_name(e.kind()), e.what());
        send(r.peer, protocol::encode(protocol::ErrorMsg{static_cast<std::uint32_t>(protocol::error_code(e.kind())), e.what()}));
        peers_.erase(r.peer);
      }
      return;
    }
    if (auto* h = std::get_if<protocol::Hello>(&msg)) {
      peer = Peer(now);
      peer.session.open();
      log_ << "precompute_node: interact node '" << h->name << "' joined" << std::endl;
      send(r.peer, protocol::encode(hello()));
      return;
    }
    if (!known) {
      // A peer we do not know (we restarted, or it skipped its hello): ask for a hello.
      send(r.peer, protocol::encode(hello()));
      return;
    }
    if (auto* s = std::get_if<protocol::ViewStateMsg>(&msg)) {
      if (s->version == peer.last_state) return;
      if (const std::string why = state_refusal(*s); !why.empty()) {
        peer.last_state = s->version;
        refuse(r.peer, "view_state", why);
        send(r.peer, protocol::encode(protocol::ErrorMsg{
                         static_cast<std::uint32_t>(protocol::error_code(protocol::DecodeError::Kind::Oversized)), why}));
        return;
      }
      peer.last_state = s->version;
      peer.state = std::move(*s);
      ++peer.state_serial;
      // A state whose G-buffer the peer holds (a candidate it took) needs no precompute.
      if (peer.state->held) peer.computed_serial = peer.state_serial;
    } else if (auto* rest = std::get_if<protocol::RestMsg>(&msg)) {
      // A new rest (or its end) replaces the last: its passes not yet sent are dropped.
      if (!peer.rest || rest->serial != peer.rest->serial) {
        peer.passes.clear();
        peer.next_sample = 1;
        if (rest->samples > 1)
          peer.rest = std::move(*rest);
        else
          peer.rest.reset();
      }
    } else if (auto* h = std::get_if<protocol::HintsMsg>(&msg)) {
      // Newer hints replace the last; a candidate computed but not sent is of older guesses.
      if (!peer.hints || h->serial > peer.hints->serial) {
        peer.hints = std::move(*h);
        peer.next_candidate = 0;
        peer.candidate.reset();
      }
    } else if (auto* c = std::get_if<protocol::Credit>(&msg)) {
      peer.session.grant(c->frames);
    } else if (auto* e = std::get_if<protocol::ErrorMsg>(&msg)) {
      said_.say("error:" + e->message, "peer reports: " + e->message);
    }
  }

  protocol::Hello hello() const {
    return protocol::Hello{protocol::kVersion, protocol::Role::Precompute, limits_.scene_hash, "precompute_node"};
  }

  void send(const std::string& peer, const std::vector<std::uint8_t>& bytes) { link_.send(peer, bytes); }

  void keep_alive() {
    const auto now = Clock::now();
    if (ring_) ring_->heartbeat();
    const std::optional<protocol::Heartbeat> heartbeat = beats_.due(now);
    if (!heartbeat) return;
    const auto beat = protocol::encode(*heartbeat);
    // Every second, the counters too: the interact node shows them.
    std::vector<std::uint8_t> stats;
    if (heartbeat->seq % 4 == 0)
      stats = protocol::encode(protocol::Stats{now_ns(), received_, dropped_, frames_sent_, frames_skipped_, 0,
                                               bytes_sent_, 0, frames_computed_, last_compute_ms_});
    log_refusal_counts(std::chrono::seconds(10));
    for (auto it = peers_.begin(); it != peers_.end();) {
      if (it->second.session.silent(now)) {
        if (it->second.session.is_open())
          log_ << "precompute_node: an interact node went silent; dropped it" << std::endl;
        it = peers_.erase(it);
        continue;
      }
      if (it->second.session.is_open()) {
        send(it->first, beat);
        if (!stats.empty()) send(it->first, stats);
      }
      ++it;
    }
  }

  // The first peer after `last` (in turn, wrapping round) for which `wants` holds, or end().
  std::map<std::string, Peer>::iterator next_peer(const std::string& last, bool (Peer::*wants)() const) {
    auto it = peers_.upper_bound(last);
    for (std::size_t i = 0; i <= peers_.size(); ++i, ++it) {
      if (it == peers_.end()) it = peers_.begin();
      if (it == peers_.end()) break;
      if (((it->second).*wants)()) return it;
    }
    return peers_.end();
  }

  // Precomputes one peer's newest state, every view of it, the peers with work in turn;
  // newer states that arrive meanwhile wait in the link and replace the peer's when it is
  // done. A state too big to hold, or a precompute that fails, is refused with one line
  // to the peer and the log; the service carries on with the next state.
  void compute() {
    const auto it = next_peer(last_computed_, &Peer::work_waiting);
    if (it == peers_.end()) return speculate();
    last_computed_ = it->first;
    Peer& peer = it->second;
    const std::uint64_t serial = peer.state_serial;
    try {
      compute_state(it->first, peer);
    } catch (const std::exception& e) {
      said_.say(std::string("compute:") + e.what(),
                std::string("cannot precompute a view state: ") + e.what());
      send(it->first, protocol::encode(protocol::ErrorMsg{static_cast<std::uint32_t>(protocol::ErrorCode::Internal),
                                                          one_line(e.what())}));
    }
    peer.computed_serial = serial;
  }

  void compute_state(const std::string& peer_id, Peer& peer) {
    const protocol::ViewStateMsg& s = *peer.state;
    place_objects(s.transforms);
    for (const auto& view : s.views) {
      const auto t0 = Clock::now();
      scene_.set_eye(view.camera.eye);  // headlights follow each view's eye
      auto& recycle = peer.recycle[view.id];
      // A band of the view's rows where the peer asked for one (one of several nodes serving it).
      auto trace = [&](const std::atomic<bool>* cancel) {
        return precompute(scene_, view.camera, view.width, view.height, s.depth, s.selection, nullptr,
                          std::move(recycle), view.rows, cancel);
      };
      // A navigation state's is cancelled by a newer state that is not one: the stop.
      auto stop = [&](const protocol::Message& m) {
        const auto* newer = std::get_if<protocol::ViewStateMsg>(&m);
        return newer && newer->version > s.version && !newer->navigation;
      };
      recycle = s.navigation ? listening_while(peer_id, trace, stop) : trace(nullptr);
      if (!recycle) {
        ++cancelled_;
        return;
      }
      const float ms = std::chrono::duration<float, std::milli>(Clock::now() - t0).count();
      last_compute_ms_ = ms;
      Ready& ready = peer.ready[view.id];
      // A frame the peer did not take before this one replaces it: skipped, not queued.
      if (!ready.bytes.empty() && peer.sent[view.id] < ready.serial) ++frames_skipped_;
      ready.serial = ++ready_serial_;
      ready.state_version = s.version;
      ++frames_computed_;
      if (ring_name()) {
        // The ring serves the interact node on this host, which reads at its own pace:
        // the frame is encoded straight into a slot and published now.
        const std::size_t size = protocol::encode_frame_into(*recycle, s.version, view.id, protocol::Compression::None,
                                                             ms, now_ns(), [&](std::size_t n) { return ring_slot(n); });
        ring_->publish(size);
        peer.sent[view.id] = ready.serial;
        ++frames_sent_;
        bytes_sent_ += size;
      } else {
        ready.bytes = protocol::encode_frame(*recycle, s.version, view.id, options_.compression, ms, now_ns(),
                                             std::move(ready.bytes));
        // Deep trees can outgrow what was known at the state's arrival (one node a pixel).
        if (ready.bytes.size() > limits_.max_message_bytes) {
          const std::size_t mib = ready.bytes.size() >> 20;
          ready = Ready{};
          throw Error("a view's frame came to " + std::to_string(mib) + " MiB, more than the " +
                      std::to_string(limits_.max_message_bytes >> 20) + " MiB a message may hold");
        }
      }
    }
  }

  // Sets the scene's objects where `transforms` says.
  void place_objects(const std::vector<glm::mat4>& transforms) {
    for (ObjectId id = 0; id < scene_.object_count() && id < transforms.size(); ++id)
      if (scene_.transform(id) != transforms[id]) scene_.set_transform(id, transforms[id]);
  }

  // Runs `work(cancel)` on a thread of its own while this one listens to the link: what
  // comes meanwhile is held back for receive(), in order, and the first message of the
  // same peer for which `moot(message)` holds (it makes the work's result worthless: the
  // camera stopped, or the view moved) sets `cancel`, so that the work that message asks
  // for starts now instead of after this.
  template <class Work, class Moot>
  auto listening_while(const std::string& peer_id, Work&& work, Moot&& moot)
      -> decltype(work(static_cast<const std::atomic<bool>*>(nullptr))) {
    std::atomic<bool> cancel{false}, done{false};
    decltype(work(&cancel)) result{};
    std::exception_ptr error;
    std::thread worker([&] {
      try {
        result = work(&cancel);
      } catch (...) {
        error = std::current_exception();
      }
      done.store(true);
    });
    while (!done.load()) {
      auto r = link_.receive(kListenStep);
      if (!r) continue;
      if (!cancel.load() && r->peer == peer_id) {
        // What does not decode is left for handle() to count and say.
        try {
          if (moot(protocol::decode(r->bytes, limits_, r->owner))) cancel.store(true);
        } catch (const protocol::DecodeError&) {
        }
      }
      held_back_.push_back(std::move(*r));
    }
    worker.join();
    if (error) std::rethrow_exception(error);
    return result;
  }

  // With no state to precompute: the next candidate of a peer's hints, the peers in turn,
  // each computed once; with none, a refinement pass. A state that arrives meanwhile waits
  // for this one precompute to end, and goes before the next candidate.
  void speculate() {
    const auto it = next_peer(last_speculated_, &Peer::candidate_waiting);
    if (it == peers_.end()) return refine();
    last_speculated_ = it->first;
    Peer& peer = it->second;
    const protocol::HintsMsg& hints = *peer.hints;
    const std::vector<ObjectId>& selection = hints.candidates[peer.next_candidate++];
    CandidateKey key{hints.state_version, hints.transforms, selection};
    if (std::find(peer.computed.begin(), peer.computed.end(), key) != peer.computed.end()) return;
    try {
      place_objects(hints.transforms);
      // Views of a wall are peers of their own: a peer with several views gets candidates
      // for its first only.
      const protocol::View& view = peer.state->views.front();
      const auto t0 = Clock::now();
      scene_.set_eye(view.camera.eye);
      peer.candidate_recycle = precompute(scene_, view.camera, view.width, view.height, peer.state->depth, selection,
                                          nullptr, std::move(peer.candidate_recycle));
      const float ms = std::chrono::duration<float, std::milli>(Clock::now() - t0).count();
      // Candidates always go over the link, also where frames go through the ring.
      peer.candidate = protocol::encode_frame(*peer.candidate_recycle, hints.state_version, view.id, link_compression(),
                                              ms, now_ns(), {}, hints.serial);
      if (peer.candidate->size() > limits_.max_message_bytes) peer.candidate.reset();
      ++candidates_computed_;
    } catch (const std::exception& e) {
      said_.say(std::string("candidate:") + e.what(),
                std::string("cannot precompute a candidate: ") + e.what());
    }
    peer.computed.push_back(std::move(key));
    if (peer.computed.size() > kCandidatesRemembered) peer.computed.pop_front();
  }

  // Passes and candidates always go over the link, compressed, also where frames go
  // through the ring.
  protocol::Compression link_compression() const {
    return ring_name() ? protocol::Compression::Lz4 : options_.compression;
  }

  // With no state to precompute: the next refinement pass of a resting peer, the peers in
  // turn. Each view is traced fully (the whole scene at the rest's transforms) through
  // sub-pixel sample next_sample; pass 0 is the interact node's own exact frame.
  void refine() {
    const auto it = next_peer(last_refined_, &Peer::refinement_waiting);
    if (it == peers_.end()) return;
    last_refined_ = it->first;
    Peer& peer = it->second;
    const protocol::RestMsg& rest = *peer.rest;
    // A pass is a full trace, longer than any precompute: any new state or rest of the peer
    // (the view moved) cancels it, so that the first navigation G-buffer does not wait.
    auto moved = [&](const protocol::Message& m) {
      const auto* other = std::get_if<protocol::RestMsg>(&m);
      return std::holds_alternative<protocol::ViewStateMsg>(m) || (other && other->serial != rest.serial);
    };
    try {
      place_objects(rest.transforms);
      const Tracer tracer(scene_, peer.state->depth);
      for (const auto& view : peer.state->views) {
        const auto t0 = Clock::now();
        scene_.set_eye(view.camera.eye);
        protocol::PassMsg pass{rest.serial, view.id, peer.next_sample, 0.0f, 0, Image(view.width, view.height)};
        const bool traced = listening_while(
            it->first,
            [&](const std::atomic<bool>* cancel) {
              return tracer.render(view.camera, pass.radiance, nullptr, peer.next_sample, cancel);
            },
            moved);
        if (!traced) {
          ++cancelled_passes_;
          return;
        }
        pass.compute_ms = std::chrono::duration<float, std::milli>(Clock::now() - t0).count();
        pass.sent_ns = now_ns();
        peer.passes.push_back(protocol::encode(pass, link_compression()));
        ++passes_computed_;
      }
    } catch (const std::exception& e) {
      said_.say(std::string("refine:") + e.what(),
                std::string("cannot trace a refinement pass: ") + e.what());
      peer.rest.reset();
      return;
    }
    ++peer.next_sample;
  }

  const std::string* ring_name() const { return options_.shm.empty() ? nullptr : &options_.shm; }

  void deliver() {
    for (auto& [peer_id, peer] : peers_) {
      if (!peer.session.is_open()) continue;
      for (auto& [view, ready] : peer.ready) {
        auto& sent = peer.sent[view];
        if (ready.serial <= sent) continue;
        // (Frames for the ring were published when computed.)
        if (!peer.session.has_credit()) break;
        // A frame that waited for credit says when it left, not when it was ready.
        protocol::stamp_sent(ready.bytes, now_ns());
        if (!link_.send(peer_id, ready.bytes)) continue;
        peer.session.spend();
        sent = ready.serial;
        ++frames_sent_;
        bytes_sent_ += ready.bytes.size();
      }
      // A candidate after the frames, then refinement passes, on the same credit; not
      // while a state the peer asked for waits to be computed: its frame will want the credit.
      if (peer.candidate && peer.session.has_credit() && !peer.work_waiting()) {
        protocol::stamp_sent(*peer.candidate, now_ns());
        if (link_.send(peer_id, *peer.candidate)) {
          peer.session.spend();
          bytes_sent_ += peer.candidate->size();
          peer.candidate.reset();
        }
      }
      while (!peer.passes.empty() && peer.session.has_credit()) {
        if (!link_.send(peer_id, peer.passes.front())) break;
        peer.session.spend();
        bytes_sent_ += peer.passes.front().size();
        peer.passes.pop_front();
      }
    }
  }

  // A slot of the ring for a frame of `bytes`, the ring made (again, larger) if it has none
  // that big.
  std::span<std::uint8_t> ring_slot(std::size_t bytes) {
    if (!ring_ || ring_->slot_bytes() < bytes) {
      ring_.reset();
      ring_.emplace(protocol::ShmRing::create(options_.shm, bytes + bytes / 4, 3, options_.shm_checksum));
    }
    return ring_->begin_write(bytes);
  }

  PrecomputeOptions options_;
  std::ostream& log_;
  std::unique_ptr<protocol::ShmWriterLock> ring_lock_;  // first: a second writer stops before it binds
  SceneDesc desc_;
  Scene scene_;
  protocol::Limits limits_;
  std::optional<protocol::CurveServer> curve_;
  protocol::RouterLink link_;

  static std::optional<protocol::CurveServer> curve_of(const PrecomputeOptions& o) {
    if (o.curve_keys.empty()) return std::nullopt;
    return protocol::load_curve_server(o.curve_keys, o.curve_allow);
  }
  std::optional<protocol::ShmRing> ring_;
  std::map<std::string, Peer> peers_;
  std::string last_computed_;  // the peer whose state was computed last
  std::string last_refined_;   // the peer whose refinement pass was traced last
  std::string last_speculated_;  // the peer whose candidate was computed last
  std::uint64_t passes_computed_ = 0, candidates_computed_ = 0;
  std::uint64_t ready_serial_ = 0;
  protocol::SaidOnce said_{log_, "precompute_node"};
  struct Refusals {
    std::uint64_t count = 0;
    Clock::time_point last;
    std::string why;
  };
  std::map<std::pair<std::string, std::string>, Refusals> refusals_;  // (peer, kind)
  protocol::Heartbeats beats_;
  std::deque<protocol::Received> held_back_;  // came during listening_while, not yet handled
  std::uint64_t frames_computed_ = 0, dropped_ = 0, received_ = 0;
  std::uint64_t cancelled_ = 0, cancelled_passes_ = 0;  // navigation frames at a stop, passes at a move
  std::uint64_t frames_sent_ = 0, frames_skipped_ = 0, bytes_sent_ = 0;
  float last_compute_ms_ = 0.0f;
};

}  // namespace

void run_precompute(const PrecomputeOptions& options, const std::atomic<bool>& stop, std::ostream& log) {
  std::unique_ptr<tbb::global_control> threads;
  if (options.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, options.threads);
  Service service(options, log);
  service.run(stop);
}

}  // namespace splitray
