#include "interact_node/wall_view.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <ostream>

#include "core/error.h"
#include "core/image.h"
#include "interact_node/remote.h"
#include "interact_node/script_report.h"
#include "interact_node/setup.h"
#include "protocol/peer.h"
#include "protocol/zmq_link.h"

namespace splitray {

namespace {

using Clock = std::chrono::steady_clock;

std::uint64_t realtime_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

}  // namespace

WallViewNode::WallViewNode(const InteractOptions& o, Scene& scene, std::ostream& log)
    : o_(o), log_(log), wall_(load_wall(o.wall)), output_(find_output(wall_, o.view)),
      limits_(protocol::limits_for(scene.desc())), started_(Clock::now()), last_hello_(started_),
      said_(log, "interact_node"),
      frames_kept_(static_cast<std::size_t>(o.keep_frames) * output_.views.size()), t0_(started_) {
  for (const WallView& v : output_.views) {
    Eye e;
    e.view = v;
    if (eyes_.empty()) {
      e.scene = &scene;
    } else {
      // Each eye moves its own copy of the scene's objects, as its own session would.
      e.own_scene = std::make_unique<Scene>(scene.desc());
      e.scene = e.own_scene.get();
    }
    e.remote = connect_remote(remote_config(o), *e.scene, log);
    e.session = make_session(o, *e.scene, wall_.width, wall_.height, e.remote.get());
    // A wall shows one exact frame a version on every screen: no view refines on its own.
    e.session->set_max_spp(1);
    eyes_.push_back(std::move(e));
  }
  std::optional<protocol::CurveClient> curve;
  if (!o.curve_bus.empty()) curve = protocol::load_curve_client(o.curve_keys, o.curve_bus);
  bus_ = std::make_unique<protocol::SubscribeLink>(o.subscribe, curve ? &*curve : nullptr);
  if (!o.barrier.empty()) {
    barrier_ = std::make_unique<protocol::DealerLink>(o.barrier, curve ? &*curve : nullptr);
    barrier_hello_ = protocol::encode(
        protocol::Hello{protocol::kVersion, protocol::Role::Interact, limits_.scene_hash, "wall view " + o.view});
  }
  if (!o.out.empty()) make_output_folder(o.out);
  log_ << "interact_node: wall view '" << output_.name << "' (view";
  for (const Eye& e : eyes_) log_ << ' ' << e.view.id;
  log_ << ") of the states on " << o.subscribe << (barrier_ ? ", swapping with the barrier on " + o.barrier : "")
       << std::endl;
}

WallViewNode::~WallViewNode() = default;

void WallViewNode::receive(std::chrono::milliseconds wait) {
  for (int i = 0; i < 256; ++i) {
    auto r = bus_->receive(i == 0 ? wait : std::chrono::milliseconds(0));
    if (!r) break;
    try {
      protocol::Message m = protocol::decode(r->bytes, limits_);
      if (auto* h = std::get_if<protocol::Hello>(&m)) {
        if (h->role != protocol::Role::StateOwner) throw Error("a hello from a node that is not a state owner");
        owner_known_ = heard_ever_ = true;
        last_hello_ = Clock::now();
      } else if (auto* s = std::get_if<protocol::ViewStateMsg>(&m)) {
        if (!owner_known_) continue;  // nothing before the owner's hello
        ++states_;
        // Two views rendered the same state iff they got the same bytes from the one owner.
        const std::uint64_t h = protocol::message_hash(r->bytes);
        if (h == (next_ ? next_hash_ : hash_)) continue;  // the owner repeating itself
        next_ = std::move(*s);
        next_hash_ = h;
      } else if (auto* w = std::get_if<protocol::SwapMsg>(&m)) {
        if (owner_known_) swap_seen_ = std::max(swap_seen_, w->version);
      }
    } catch (const std::exception& e) {
      ++dropped_;
      if (auto* d = dynamic_cast<const protocol::DecodeError*>(&e);
          d && (d->kind() == protocol::DecodeError::Kind::WrongScene ||
                d->kind() == protocol::DecodeError::Kind::WrongVersion))
        owner_known_ = false;
      const std::string why = one_line(e.what());
      said_.say("drop:" + why, "dropped a message from the state owner: " + why + " (more are counted, not logged)");
    }
  }
  // A failed part is said, not waited for.
  const auto silent = Clock::now() - last_hello_;
  if (!heard_ever_ && silent > kOwnerFirstHello)
    throw Error("no state owner on " + o_.subscribe + " within " + std::to_string(kOwnerFirstHello.count()) +
                " s: is it running, on this endpoint, with this scene?");
  if (heard_ever_ && silent > protocol::kPeerSilence)
    throw Error("the state owner on " + o_.subscribe + " has been silent for " +
                std::to_string(protocol::kPeerSilence.count()) + " s: it stopped, or this view cannot reach it");
}

// A frame from a G-buffer of the current state: what the view shows once all is in.
bool WallViewNode::settled(const FrameStats& s, const Eye& e) const {
  if (s.mode == RenderMode::Warped) return false;
  if (!e.remote) return true;
  return s.mode == RenderMode::Split && s.source != protocol::Transport::Self;
}

void WallViewNode::send_ready(std::uint64_t shown_version, std::uint64_t shown_ns) {
  if (!barrier_) return;
  // The owner takes Ready only from a peer that said hello: said before each, so that a
  // hello lost while the link connects (or to an owner that restarted) costs nothing.
  barrier_->send(barrier_hello_);
  for (const Eye& e : eyes_)
    barrier_->send(protocol::encode(protocol::ReadyMsg{e.view.id, version_, shown_version, shown_ns}));
}

void WallViewNode::shown(std::uint64_t version, bool late, const std::function<void(std::uint64_t)>& show) {
  show(version);
  const std::uint64_t t = realtime_ns();
  shown_ = true;
  current_["shown_ns"] = t;
  current_["late"] = late;
  if (late) ++late_;
  send_ready(version, t);
}

void WallViewNode::leave() {
  if (version_ == 0 || !eyes_.front().last) return;
  if (!current_.contains("shown_ns")) current_["shown"] = false;
  written_.push_back(current_);
  if (!o_.out.empty() && !o_.stats_only)
    for (const Eye& e : eyes_) {
      char name[48];
      std::snprintf(name, sizeof name, "frame_v%04llu%s.exr", static_cast<unsigned long long>(version_),
                    eyes_.size() == 1 ? "" : e.view.eye < 0 ? "_left" : "_right");
      const std::string path = (std::filesystem::path(o_.out) / name).string();
      write_exr(path, e.session->image(), o_.exr_pixel);
      frames_kept_.written(path);
    }
  for (Eye& e : eyes_) e.last.reset();
}

bool WallViewNode::step(std::chrono::milliseconds wait, const std::function<void(std::uint64_t)>& show) {
  receive(wait);
  bool changed = false;
  if (next_) {
    protocol::ViewStateMsg next = std::move(*next_);
    next_.reset();
    bool fits = next.transforms.size() == eyes_.front().scene->object_count();
    std::vector<const protocol::View*> mine;
    for (const Eye& e : eyes_) {
      const auto it = std::find_if(next.views.begin(), next.views.end(),
                                   [&](const protocol::View& v) { return v.id == e.view.id; });
      fits = fits && it != next.views.end() && it->width == wall_.width && it->height == wall_.height;
      mine.push_back(it != next.views.end() ? &*it : nullptr);
    }
    if (!fits) {
      ++dropped_;
      said_.say("no-view", "a state without view " + std::to_string(eyes_.front().view.id) + " of " +
                               std::to_string(wall_.width) + "x" + std::to_string(wall_.height) +
                               ": is the state owner's wall file this one?");
    } else {
      leave();
      version_ = next.version;
      hash_ = next_hash_;
      shown_ = ready_sent_ = false;
      current_ = {{"version", version_}, {"state_hash", hash_}};
      for (std::size_t i = 0; i < eyes_.size(); ++i) {
        Session& s = *eyes_[i].session;
        s.set_camera(mine[i]->camera);
        s.select(next.selection);
        s.set_transforms(next.transforms);
      }
      changed = true;
    }
  }
  if (version_ == 0) return false;
  bool rendered = false;
  for (Eye& e : eyes_) {
    if (e.remote) e.remote->poll(std::chrono::milliseconds(0));
    const std::uint64_t arrived = e.remote ? e.remote->counters().frames : 0;
    // Render when the state changed, or when a precompute's frame may settle it.
    if (!changed && !(e.last && !settled(*e.last, e) && arrived != e.remote_frames)) continue;
    e.remote_frames = arrived;
    const auto r0 = Clock::now();
    e.last = e.session->render();
    render_ms_ += std::chrono::duration<double, std::milli>(Clock::now() - r0).count();
    ++renders_;
    ++modes_[mode_name(e.last->mode)];
    if (!served_since_ && e.remote && e.last->mode != RenderMode::Full && e.last->source != protocol::Transport::Self)
      served_since_ = Clock::now();
    if (served_since_) ++served_renders_;
    // Embedded, what this view's precompute traced: rays by kind (the cost of a frustum).
    if (e.last->precomputed)
      current_["precompute"][e.view.name] = {{"ms", e.last->precompute_ms}, {"rays", rays_json(e.last->precompute_rays)}};
    rendered = true;
  }
  if (rendered) {
    current_["mode"] = mode_name(eyes_.front().last->mode);
    current_["source"] = protocol::to_string(eyes_.front().last->source);
    if (eyes_.size() > 1) {
      current_["eyes"] = nlohmann::json::array();
      for (const Eye& e : eyes_)
        current_["eyes"].push_back({{"view", e.view.name}, {"mode", mode_name(e.last->mode)}, {"source", protocol::to_string(e.last->source)}});
    }
  }
  // When to show: a later frame of a version already shown (the exact one after a warped
  // one) at once; the first without a barrier at once; with one on the owner's Swap, or at
  // once where the owner swapped past this version already (this view was late).
  if (rendered && shown_) {
    show(version_);
  } else if (!shown_ && (rendered || ready_sent_)) {
    if (!barrier_) {
      shown(version_, false, show);
    } else if (swap_seen_ > version_ || (swap_seen_ == version_ && !ready_sent_)) {
      shown(version_, true, show);
    } else if (swap_seen_ == version_) {
      shown(version_, false, show);
    } else if (!ready_sent_) {
      send_ready(0, 0);
      ready_sent_ = true;
    }
  }
  if (o_.until_version <= 0 || version_ < static_cast<std::uint64_t>(o_.until_version) || !shown_) return false;
  return std::all_of(eyes_.begin(), eyes_.end(), [&](const Eye& e) { return e.last && settled(*e.last, e); });
}

void WallViewNode::finish() {
  leave();
  if (!o_.out.empty())
    write_stats(o_.out, report());
}

nlohmann::json WallViewNode::report() const {
  const double seconds = std::chrono::duration<double>(Clock::now() - t0_).count();
  nlohmann::json report{{"view", output_.name}, {"view_id", eyes_.front().view.id},
                        {"width", wall_.width}, {"height", wall_.height},
                        {"states", states_},    {"dropped", dropped_},
                        {"renders", renders_},  {"seconds", seconds},
                        {"late", late_},        {"versions", written_}};
  if (eyes_.size() > 1) {
    report["stereo"] = stereo_mode_name(output_.layout);
    report["view_ids"] = nlohmann::json::array();
    for (const Eye& e : eyes_) report["view_ids"].push_back(e.view.id);
  }
  report["render_ms_mean"] = renders_ ? render_ms_ / static_cast<double>(renders_) : 0.0;
  if (served_since_)
    report["served"] = {{"renders", served_renders_},
                        {"seconds", std::chrono::duration<double>(Clock::now() - *served_since_).count()}};
  report["renders_by_mode"] = modes_;
  const Eye& e = eyes_.front();
  if (e.remote) report["link"] = link_report(*e.remote);
  return report;
}

}  // namespace splitray
