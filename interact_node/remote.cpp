#include "interact_node/remote.h"

#include <algorithm>
#include <cmath>
#include <ostream>
#include <random>

#include "core/error.h"
#include "core/precompute.h"
#include "core/row_bands.h"
#include "protocol/shm_ring.h"
#include "protocol/zmq_link.h"

namespace splitray {

namespace {

using Clock = std::chrono::steady_clock;

// States sent that frames may still name: with a state a frame while the camera moves,
// a second of them at 120 Hz, so that a precompute node a second behind is still heard.
constexpr std::size_t kStatesKept = 128;
// The weight of a new measurement in the link's latency.
constexpr double kLatencyWeight = 0.25;

}  // namespace

RemoteSource::RemoteSource(const Scene& scene, const std::string& endpoint, const std::string& shm_name,
                           std::ostream& log, const protocol::CurveClient* curve)
    : scene_(scene), log_(log), link_kind_(protocol::link_transport(endpoint)), shm_name_(shm_name),
      // Versions of every session from a random base: a frame for an earlier session's
      // state (still in the shared-memory ring, or in flight) never names one of ours.
      version_((std::uint64_t{std::random_device{}()} | 1u) << 32), session_(Clock::now()),
      said_(log, "interact_node") {
  limits_ = protocol::limits_for(scene.desc());
  link_ = std::make_unique<protocol::DealerLink>(endpoint, curve);
  endpoint_ = endpoint;
}

RemoteSource::RemoteSource(const Scene& scene, const std::vector<std::string>& endpoints, std::ostream& log,
                           const protocol::CurveClient* curve)
    : scene_(scene), log_(log), link_kind_(protocol::link_transport(endpoints.front())),
      version_((std::uint64_t{std::random_device{}()} | 1u) << 32), session_(Clock::now()),
      said_(log, "interact_node") {
  limits_ = protocol::limits_for(scene.desc());
  hints_on_ = false;
  for (const std::string& e : endpoints) {
    bands_.push_back(std::make_unique<RemoteSource>(scene, e, "", log, curve));
    bands_.back()->set_hints(false);
  }
  endpoint_ = endpoints.front();
  for (std::size_t i = 1; i < endpoints.size(); ++i) endpoint_ += "," + endpoints[i];
}

RemoteSource::~RemoteSource() = default;

void RemoteSource::set_state(const Camera& camera, int width, int height, int depth,
                             const std::vector<ObjectId>& selection, bool navigation) {
  protocol::ViewStateMsg s;
  s.views.push_back({0, camera, width, height, rows_});
  s.navigation = navigation;
  s.selection = normalise_selection(scene_, selection);
  s.depth = depth;
  for (ObjectId id = 0; id < scene_.object_count(); ++id) s.transforms.push_back(scene_.transform(id));
  // O's own transforms do not change R's G-buffers: compare the rest only.
  auto same_for_r = [&](const protocol::ViewStateMsg& a) {
    if (a.views != s.views || a.selection != s.selection || a.depth != s.depth) return false;
    for (ObjectId id = 0; id < s.transforms.size(); ++id) {
      if (std::binary_search(s.selection.begin(), s.selection.end(), id)) continue;
      if (a.transforms[id] != s.transforms[id]) return false;
    }
    return true;
  };
  if (has_state_ && same_for_r(state_)) return;
  has_state_ = true;
  if (!bands_.empty()) {
    // The view's state; its bands are asked for it when the round in flight is done.
    s.version = ++version_;
    state_ = std::move(s);
    current_.reset();
    return start_round();
  }
  end_rest();
  s.version = ++version_;
  state_ = s;
  // The current state's frame is now of an earlier one: still a source to warp from.
  if (current_ && !current_->candidate && (!newest_ || newest_->state_version < current_->state_version))
    newest_ = std::move(current_);
  current_.reset();
  // A candidate that serves the new state: the precompute node need not compute it.
  use_candidate();
  state_.held = current_.has_value();
  remember_and_send_state();
}

void RemoteSource::remember_and_send_state() {
  sent_.push_back(state_);
  sent_at_.push_back(Clock::now());
  if (sent_.size() > kStatesKept) {
    sent_.pop_front();
    sent_at_.pop_front();
  }
  send_state();
}

void RemoteSource::hint(std::vector<std::vector<ObjectId>> candidates) {
  if (!has_state_ || !hints_on_) return;
  std::vector<std::vector<ObjectId>> kept;
  for (auto& c : candidates) {
    c = normalise_selection(scene_, std::move(c));
    if (c.empty() || c == state_.selection || std::find(kept.begin(), kept.end(), c) != kept.end()) continue;
    if (kept.size() == kCandidatesKept) break;
    kept.push_back(std::move(c));
  }
  protocol::HintsMsg h{hints_.serial + 1, version_, {}, std::move(kept)};
  for (ObjectId id = 0; id < scene_.object_count(); ++id) h.transforms.push_back(scene_.transform(id));
  if (h.state_version == hints_.state_version && h.transforms == hints_.transforms &&
      h.candidates == hints_.candidates)
    return;
  hints_ = std::move(h);
  hints_sent_.push_back(hints_);
  if (hints_sent_.size() > kStatesKept) hints_sent_.pop_front();
  send_hints();
}

void RemoteSource::send_hints() {
  if (hints_.serial == 0 || !session_.is_open()) return;
  if (link_->send(protocol::encode(hints_))) ++counters_.hints_sent;
}

void RemoteSource::take_candidate(const protocol::FrameMsg& f, protocol::Transport via) {
  ++counters_.candidates;
  const auto h = std::find_if(hints_sent_.begin(), hints_sent_.end(),
                              [&](const protocol::HintsMsg& m) { return m.serial == f.hint_serial; });
  const auto s = std::find_if(sent_.begin(), sent_.end(),
                              [&](const protocol::ViewStateMsg& m) { return m.version == f.state_version; });
  if (h == hints_sent_.end() || s == sent_.end() || h->state_version != f.state_version || f.view_id != 0) {
    ++counters_.candidates_stale;
    return;
  }
  // The frame names its selection; the transforms are those its hints were sent with.
  auto g = std::make_shared<GBuffer>(*f.gbuffer);
  g->state.transforms = h->transforms;
  std::erase_if(candidates_, [&](const RemoteFrame& c) { return c.gbuffer->state.selection == g->state.selection; });
  candidates_.push_front(RemoteFrame{std::move(g), via, f.state_version, f.compute_ms, f.sent_ns, true});
  if (candidates_.size() > kCandidatesKept) candidates_.pop_back();
  // It may serve the state already: the click came before its candidate.
  if (!current_) use_candidate();
}

void RemoteSource::use_candidate() {
  const protocol::View& view = state_.views.front();
  for (const RemoteFrame& c : candidates_) {
    // The state checks decide: camera, size, depth, selection, and every object of R
    // where it was when the candidate was computed.
    if (!c.gbuffer->state.serves(scene_, view.camera, view.width, view.height, state_.depth, state_.selection))
      continue;
    current_ = c;
    newest_.reset();
    ++counters_.candidates_used;
    return;
  }
}

void RemoteSource::rest(std::uint32_t samples) {
  // Refinement passes are of the whole view: the top band's node traces them.
  if (!bands_.empty()) return bands_.front()->rest(samples);
  if (!has_state_ || samples <= 1 || (rest_.samples == samples && rest_.state_version == version_)) return;
  passes_.clear();
  rest_ = {rest_.serial + 1, version_, {}, samples};
  for (ObjectId id = 0; id < scene_.object_count(); ++id) rest_.transforms.push_back(scene_.transform(id));
  send_rest();
}

void RemoteSource::end_rest() {
  if (!bands_.empty()) return bands_.front()->end_rest();
  if (rest_.samples == 0) return;
  passes_.clear();
  rest_ = {rest_.serial + 1, version_, rest_.transforms, 0};
  send_rest();
  rest_.samples = 0;
}

void RemoteSource::send_rest() {
  if (session_.is_open()) link_->send(protocol::encode(rest_));
}

const Image* RemoteSource::pass(std::uint32_t sample) const {
  if (!bands_.empty()) return bands_.front()->pass(sample);
  const auto it = passes_.find(sample);
  return it == passes_.end() ? nullptr : &it->second.radiance;
}

void RemoteSource::send_hello(Clock::time_point now) {
  session_.hello_sent(now);
  link_->send(protocol::encode(
      protocol::Hello{protocol::kVersion, protocol::Role::Interact, limits_.scene_hash, "interact_node"}));
}

void RemoteSource::send_state() {
  if (!has_state_ || !session_.is_open()) return;
  if (link_->send(protocol::encode(state_))) ++counters_.states_sent;
}

void RemoteSource::poll(std::chrono::milliseconds wait) {
  if (!bands_.empty()) {
    for (std::size_t i = 0; i < bands_.size(); ++i) bands_[i]->poll(i == 0 ? wait : std::chrono::milliseconds(0));
    // The view's counters are its bands' links' together, and its own assemblies.
    RemoteCounters sum;
    sum.assembled = counters_.assembled;
    sum.assemble_ms = counters_.assemble_ms;
    for (const auto& b : bands_) sum += b->counters();
    counters_ = sum;
    peer_stats_ = bands_.front()->peer_stats();
    return assemble_bands_of();
  }
  const auto now = Clock::now();
  // Until the precompute node has said hello, say ours again: a message to a peer that
  // is not connected yet is dropped, not queued.
  if (session_.hello_due(now)) send_hello(now);
  // Nobody answered since the start: say so once (frames are traced here meanwhile).
  if (session_.unanswered(now)) {
    log_ << "interact_node: no precompute node answers at " << endpoint_ << " (for "
         << std::chrono::duration_cast<std::chrono::seconds>(protocol::kPeerSilence).count()
         << " s); frames are traced here until one does" << std::endl;
  }
  if (const auto beat = beats_.due(now)) link_->send(protocol::encode(*beat));
  // As long as the precompute node waits for us: it beats between precomputes, and one
  // precompute of a large view on a loaded host takes more than a second. (Frames never
  // wait for it either way.)
  if (session_.gone(now))
    log_ << "interact_node: the precompute node went silent" << (rows_.end != 0 ? " (a row band, at " + endpoint_ + ")" : "")
         << "; rendering on our own until it is back" << std::endl;
  for (int i = 0; i < 64; ++i) {
    auto r = link_->receive(i == 0 ? wait : std::chrono::milliseconds(0));
    if (!r) break;
    handle(r->bytes, r->owner, link_kind_);
  }
  if (!shm_name_.empty()) poll_ring();
}

void RemoteSource::handle(std::span<const std::uint8_t> bytes, std::shared_ptr<const void> owner,
                          protocol::Transport via) {
  ++counters_.received;
  protocol::Message msg;
  try {
    std::shared_ptr<GBufferLayers> spare;
    for (auto& l : layer_pool_) {
      if (!l) l = std::make_shared<GBufferLayers>();
      if (l.use_count() == 1) {
        spare = l;
        break;
      }
    }
    msg = protocol::decode(bytes, limits_, std::move(owner), std::move(spare));
  } catch (const protocol::DecodeError& e) {
    ++counters_.dropped_invalid;
    if (e.kind() == protocol::DecodeError::Kind::WrongVersion || e.kind() == protocol::DecodeError::Kind::WrongScene)
      said_.say(std::string("refuse:") + e.what(), std::string("refusing the precompute node: ") + e.what());
    else
      said_.dropped(e);
    return;
  }
  const auto now = Clock::now();
  session_.heard(now);
  if (std::holds_alternative<protocol::Hello>(msg)) {
    if (session_.is_open()) {
      // Unasked for: the precompute node does not know us (it restarted). Hello again;
      // its answer completes the handshake.
      session_.close();
      send_hello(now);
      return;
    }
    // The answer to our hello: the precompute node gets the whole state and one credit.
    log_ << "interact_node: precompute node connected" << std::endl;
    session_.open();
    opened_at_ = now;
    send_state();
    send_hints();
    if (rest_.samples > 1) send_rest();  // a restarted node does not know of the rest
    link_->send(protocol::encode(protocol::Credit{1}));
  } else if (auto* f = std::get_if<protocol::FrameMsg>(&msg)) {
    ++counters_.frames;
    if (via != protocol::Transport::Shm) link_->send(protocol::encode(protocol::Credit{1}));
    if (f->hint_serial != 0) return take_candidate(*f, via);
    const auto it = std::find_if(sent_.begin(), sent_.end(),
                                 [&](const protocol::ViewStateMsg& s) { return s.version == f->state_version; });
    if (it == sent_.end() || f->view_id != 0) {
      ++counters_.frames_stale;
      return;
    }
    // A band's frame holds the band's rows of the view, no more.
    const protocol::View& asked = it->views.front();
    if (asked.rows.end != 0 && (f->gbuffer->width() != asked.width ||
                                f->gbuffer->height() != asked.rows.pixel_rows(asked.height))) {
      ++counters_.frames_stale;
      said_.say("band-size", "dropped a frame from the precompute node at " + endpoint_ + ": " +
                                 std::to_string(f->gbuffer->width()) + "x" + std::to_string(f->gbuffer->height()) +
                                 ", not the band asked for (did it ignore the band?)");
      return;
    }
    // From the state sent to its frame here: what a camera asked for now will be late by,
    // per size of G-buffer (a navigation G-buffer comes sooner than the view's).
    {
      // From when it was sent, or from when the link opened (a state sent before the node
      // answered waited for the handshake, not for its precompute).
      const double latency =
          std::chrono::duration<double, std::milli>(now - std::max(sent_at_[it - sent_.begin()], opened_at_)).count();
      double& t = latency_[static_cast<std::size_t>(asked.width) * static_cast<std::size_t>(asked.height)];
      t = t > 0.0 ? t + kLatencyWeight * (latency - t) : latency;
    }
    // The frame does not repeat the state it was computed for: fill it in from ours.
    auto g = std::make_shared<GBuffer>(*f->gbuffer);
    g->state.selection = it->selection;
    g->state.transforms = it->transforms;
    if (asked.rows.end != 0) {
      g->state.view_height = asked.height;
      g->state.band_top = asked.rows.top();
    }
    RemoteFrame frame{std::move(g), via, f->state_version, f->compute_ms, f->sent_ns};
    if (f->state_version != version_) {
      ++counters_.frames_stale;
      // Of an earlier state: it may still be warped to the current camera (one read in
      // place from the ring keeps the ring's claim while it is the newest; a warp takes
      // what it needs of it when it adopts it).
      if (!newest_ || newest_->state_version < f->state_version) newest_ = std::move(frame);
      return;
    }
    current_ = std::move(frame);
    newest_.reset();
  } else if (auto* p = std::get_if<protocol::PassMsg>(&msg)) {
    ++counters_.passes;
    link_->send(protocol::encode(protocol::Credit{1}));
    const protocol::View& view = state_.views.front();
    if (rest_.samples <= 1 || p->rest_serial != rest_.serial || p->view_id != view.id ||
        p->radiance.width() != view.width || p->radiance.height() != view.height || p->sample >= rest_.samples) {
      ++counters_.passes_stale;
      return;
    }
    passes_[p->sample] = std::move(*p);
  } else if (auto* st = std::get_if<protocol::Stats>(&msg)) {
    peer_stats_ = *st;
  } else if (auto* e = std::get_if<protocol::ErrorMsg>(&msg)) {
    said_.say("error:" + e->message, "the precompute node reports: " + e->message);
  }
}

void RemoteSource::poll_ring() {
  if (ring_ && ring_->replaced()) {
    ring_.reset();  // frames still in use keep the old mapping alive, and no writer touches it
    claim_.reset();
    ring_seen_ = 0;
  }
  if (!ring_) {
    try {
      auto r = protocol::ShmRing::open(shm_name_);
      if (!r) return;
      ring_ = std::make_shared<protocol::ShmRing>(std::move(*r));
      log_ << "interact_node: reading frames from shared memory " << shm_name_ << std::endl;
    } catch (const Error& e) {
      said_.say(std::string("ring:") + e.what(), e.what());
      return;
    }
  }
  auto claim = ring_->claim_latest(ring_seen_);
  if (!claim) return;
  ring_seen_ = claim->sequence;
  // Read in place: the frame's layers point into the mapping, which the ring keeps; the
  // claim keeps the writer out of the slot while the frame is in use.
  const auto* before = current_ ? current_->gbuffer.get() : nullptr;
  const auto* newest_before = newest_ ? newest_->gbuffer.get() : nullptr;
  handle(claim->bytes, ring_, protocol::Transport::Shm);
  if (current_ && current_->gbuffer.get() != before) claim_ = claim;
  else if (!current_ && newest_ && newest_->gbuffer.get() != newest_before) claim_ = claim;
}

// The bands' frames `parts` of one state, assembled into the view's. None where a band
// contradicts the others.
std::optional<RemoteFrame> RemoteSource::assembled(const std::vector<const RemoteFrame*>& parts) {
  std::vector<std::shared_ptr<const GBuffer>> gbuffers;
  for (const RemoteFrame* p : parts) gbuffers.push_back(p->gbuffer);
  try {
    const auto t0 = Clock::now();
    // Into the memory of an assembled G-buffer that nothing else holds any more.
    auto slot = std::find_if(assembly_pool_.begin(), assembly_pool_.end(),
                             [](const auto& g) { return !g || g.use_count() == 1; });
    std::shared_ptr<GBuffer> g =
        assemble_bands(gbuffers, slot == assembly_pool_.end() ? nullptr : std::move(*slot));
    if (slot != assembly_pool_.end()) *slot = g;
    RemoteFrame out{std::move(g), parts.front()->via, 0, 0.0f, parts.front()->sent_ns};
    // The view's frame is as old as its oldest band, and took as long as its slowest.
    for (const RemoteFrame* p : parts) {
      out.compute_ms = std::max(out.compute_ms, p->compute_ms);
      out.sent_ns = std::min(out.sent_ns, p->sent_ns);
    }
    counters_.assemble_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ++counters_.assembled;
    return out;
  } catch (const Error& e) {
    said_.say(std::string("assemble:") + e.what(), std::string("dropped a view's row bands: ") + e.what());
    return std::nullopt;
  }
}

void RemoteSource::start_round() {
  const bool done = round_.versions.empty() || std::all_of(round_.frames.begin(), round_.frames.end(),
                                                           [](const auto& f) { return f != nullptr; });
  if (round_.version == version_ || (!done && Clock::now() - round_.started < protocol::kPeerSilence)) return;
  // Each band's source sends its own state (and numbers it). A view of fewer tile rows
  // than nodes leaves the last nodes idle.
  const protocol::View& view = state_.views.front();
  const std::vector<TileRows> rows = split_rows(view.height, static_cast<int>(bands_.size()));
  round_ = {version_, {}, std::vector<std::shared_ptr<const GBuffer>>(rows.size()), Clock::now()};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    bands_[i]->rows_ = rows[i];
    bands_[i]->set_state(view.camera, view.width, view.height, state_.depth, state_.selection, state_.navigation);
    round_.versions.push_back(bands_[i]->version());
  }
}

void RemoteSource::assemble_bands_of() {
  if (round_.versions.empty()) return;
  std::vector<const RemoteFrame*> parts;
  for (std::size_t i = 0; i < round_.versions.size(); ++i) {
    const RemoteFrame* f = bands_[i]->current();
    if (f && f->state_version == round_.versions[i]) {
      round_.frames[i] = f->gbuffer;
      parts.push_back(f);
    }
  }
  if (parts.size() == round_.versions.size() && round_.assembled != round_.version) {
    round_.assembled = round_.version;
    if (auto f = assembled(parts)) {
      f->state_version = round_.version;
      // The view's state, or one it has moved on from: then the frame to warp.
      if (round_.version == version_) {
        current_ = std::move(f);
        newest_.reset();
      } else if (!newest_ || newest_->state_version < round_.version) {
        newest_ = std::move(f);
      }
    }
  }
  start_round();
}

bool RemoteSource::still_valid(const RemoteFrame& frame) const {
  if (frame.via != protocol::Transport::Shm || !ring_ || !claim_) return true;
  return ring_->still_valid(*claim_);
}

void RemoteSource::reject_current(const std::string& why) {
  if (!bands_.empty()) {
    // Each band's frame goes too: the same bands would be assembled again.
    for (auto& b : bands_) b->reject_current(why);
    current_.reset();
    newest_.reset();
    return;
  }
  ++counters_.dropped_invalid;
  said_.say("reject:" + why, "dropped a frame from the precompute node: " + why);
  current_.reset();
  newest_.reset();
  claim_.reset();
  if (state_.held) {
    // The precompute node was told it need not compute this state: now it must.
    state_.held = false;
    state_.version = ++version_;
    remember_and_send_state();
  }
}

std::vector<std::string> split_endpoints(const std::string& connect) {
  std::vector<std::string> out;
  for (std::size_t begin = 0;;) {
    const std::size_t end = connect.find(',', begin);
    out.push_back(connect.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    if (out.back().empty()) throw Error("--connect '" + connect + "' has an empty endpoint");
    if (std::find(out.begin(), out.end() - 1, out.back()) != out.end() - 1)
      throw Error("--connect names " + out.back() + " twice: each band of rows is a precompute node of its own");
    if (end == std::string::npos) return out;
    begin = end + 1;
  }
}

std::unique_ptr<RemoteSource> connect_remote(const RemoteConfig& o, const Scene& scene, std::ostream& log) {
  // The combinations of options are checked where they are parsed; what needs files or
  // names, here.
  if (!o.shm.empty()) protocol::ShmRing::check_name(o.shm);  // at start, not when the first frame is due
  std::optional<protocol::CurveClient> curve;
  if (!o.curve_server.empty()) curve = protocol::load_curve_client(o.curve_keys, o.curve_server);
  if (o.connect.empty()) return nullptr;
  // The link takes the keys when it is made: `curve` need not outlive it.
  if (const std::vector<std::string> endpoints = split_endpoints(o.connect); endpoints.size() > 1) {
    if (!o.shm.empty()) throw Error("--shm reads one precompute node's ring; a view in row bands takes its bands over tcp or ipc");
    return std::make_unique<RemoteSource>(scene, endpoints, log, curve ? &*curve : nullptr);
  }
  auto remote = std::make_unique<RemoteSource>(scene, o.connect, o.shm, log, curve ? &*curve : nullptr);
  remote->set_hints(o.hints);
  return remote;
}

const RemoteFrame* RemoteSource::current() const { return current_ ? &*current_ : nullptr; }

const RemoteFrame* RemoteSource::newest_earlier() const { return newest_ ? &*newest_ : nullptr; }

double RemoteSource::latency_ms(std::size_t pixels) const {
  // The size's own, else the nearest size measured scaled by the pixels (the precompute
  // is most of it).
  double most = 0.0, off = 0.0;
  bool found = false;
  for (const auto& [size, ms] : latency_) {
    const double ratio = static_cast<double>(std::max<std::size_t>(pixels, 1)) / static_cast<double>(size);
    const double d = std::abs(std::log(ratio));
    if (!found || d < off) most = ms * ratio, off = d, found = true;
  }
  for (const auto& b : bands_) most = std::max(most, b->latency_ms(pixels));
  return most;
}

bool RemoteSource::connected() const {
  if (bands_.empty()) return session_.is_open();
  return std::all_of(bands_.begin(), bands_.end(), [](const auto& b) { return b->connected(); });
}

}  // namespace splitray
