// A projection wall's view node: takes the state owner's states from the bus, renders its
// view of each (one view, or both eyes of a screen in one window), and shows each version
// when the owner's swap barrier says so (docs/walls.md). The front end (headless files, a
// window) decides what showing is; this class decides when.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/scene.h"
#include "protocol/messages.h"
#include "protocol/peer.h"
#include "interact_node/options.h"
#include "interact_node/session.h"
#include "interact_node/setup.h"
#include "interact_node/wall.h"

namespace splitray {

class RemoteSource;
namespace protocol {
class SubscribeLink;
class DealerLink;
}  // namespace protocol

// A view that has had no hello from the state owner for protocol::kPeerSilence says so and
// exits non-zero (a wall that silently froze on its last state would mislead the tracked
// viewer). At start: the owner loads its scene as the views do, so its first hello may take longer.
inline constexpr std::chrono::seconds kOwnerFirstHello{15};

class WallViewNode {
 public:
  // One eye (or the one view) of the output: its own scene copy, precompute link and session.
  struct Eye {
    WallView view;
    std::unique_ptr<Scene> own_scene;  // the second eye's; the first uses the node's scene
    Scene* scene = nullptr;
    std::unique_ptr<RemoteSource> remote;
    std::unique_ptr<Session> session;
    std::optional<FrameStats> last;  // the newest frame of the current version
    std::uint64_t remote_frames = 0;
  };

  // Throws splitray::Error in one line on what it cannot start with.
  WallViewNode(const InteractOptions& options, Scene& scene, std::ostream& log);
  ~WallViewNode();

  const WallConfig& wall() const { return wall_; }
  const WallOutput& output() const { return output_; }
  const std::vector<Eye>& eyes() const { return eyes_; }

  // Takes what arrived (waiting at most `wait` for it), renders what changed, and calls
  // `show` when the frames in hand are to be shown: at once without a barrier, on the
  // owner's Swap with one. Throws Error when the owner has gone silent. Returns true once
  // --until-version is reached (every eye exact at that version, and shown).
  bool step(std::chrono::milliseconds wait, const std::function<void(std::uint64_t version)>& show);
  // The version of the frames in hand (0: none yet) and whether they were shown.
  std::uint64_t version() const { return version_; }
  // stats.json: per version, what was rendered and when it was shown.
  nlohmann::json report() const;
  // At exit, or on the error that ends it: the last version's frames, and --out's stats.json.
  // (Each version's frames are written as it is left: --out/frame_vNNNN.exr, or
  // frame_vNNNN_left.exr and _right.exr where the node renders both eyes.)
  void finish();

 private:
  void receive(std::chrono::milliseconds wait);
  bool settled(const FrameStats& s, const Eye& e) const;
  void send_ready(std::uint64_t shown_version, std::uint64_t shown_ns);
  void shown(std::uint64_t version, bool late, const std::function<void(std::uint64_t)>& show);
  void leave();

  const InteractOptions& o_;
  std::ostream& log_;
  WallConfig wall_;
  WallOutput output_;
  std::vector<Eye> eyes_;
  std::unique_ptr<protocol::SubscribeLink> bus_;
  std::unique_ptr<protocol::DealerLink> barrier_;
  std::vector<std::uint8_t> barrier_hello_;
  protocol::Limits limits_;

  bool owner_known_ = false;
  std::chrono::steady_clock::time_point started_, last_hello_;
  std::uint64_t version_ = 0, hash_ = 0;  // the state in use
  std::optional<protocol::ViewStateMsg> next_;  // the newest state received, not yet applied
  std::uint64_t next_hash_ = 0;
  bool heard_ever_ = false;
  std::uint64_t swap_seen_ = 0;                 // the newest Swap received
  bool shown_ = false;                          // the frames of version_ in hand were shown
  bool ready_sent_ = false;
  protocol::SaidOnce said_;  // each line once, bounded
  std::uint64_t states_ = 0, dropped_ = 0, renders_ = 0, late_ = 0;
  double render_ms_ = 0.0;
  std::map<std::string, std::uint64_t> modes_;
  std::optional<std::chrono::steady_clock::time_point> served_since_;
  std::uint64_t served_renders_ = 0;
  nlohmann::json written_ = nlohmann::json::array();
  KeptFiles frames_kept_;  // the EXRs in --out
  nlohmann::json current_;  // what will be written for version_
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace splitray
