// Head tracking: DTrack2 datagrams parsed, mapped to the room and checked, over a real UDP
// socket; and a wall's state owner that follows them, refusing the bad ones.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <memory>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "core/error.h"
#include "protocol/messages.h"
#include "core/scene_builders.h"
#include "tests/test_util.h"
#include "interact_node/tracker.h"
#include "interact_node/wall.h"
#include "protocol/zmq_link.h"

namespace splitray {
namespace {

// A DTrack2 datagram: a frame counter, a timestamp, and the head (body `id`) at `mm`,
// turned `deg` about the vertical, then a second body elsewhere.
std::string datagram(int id, glm::vec3 mm, float deg) {
  const float c = std::cos(glm::radians(deg)), s = std::sin(glm::radians(deg));
  std::ostringstream d;
  d << "fr 21\r\nts 39596.024760\r\n6dcal 2\r\n";
  d << "6d 2 [" << id << " 1.000][" << mm.x << " " << mm.y << " " << mm.z << " 0 " << deg << " 0][" << c << " 0 "
    << -s << " 0 1 0 " << s << " 0 " << c << "] [7 0.5][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]\r\n";
  d << "3d 0\r\n";
  return d.str();
}

void send_udp(int port, const std::string& text) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::sendto(fd, text.data(), text.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  ::close(fd);
}

TEST(Tracker, ParsesTheSixDofBodiesOfADatagram) {
  const std::vector<TrackedBody> b = parse_dtrack(datagram(3, {100, 1700, -250}, 90));
  ASSERT_EQ(b.size(), 2u);
  EXPECT_EQ(b[0].id, 3);
  EXPECT_EQ(b[0].position, glm::vec3(100, 1700, -250));
  // Column 0 is the body's x axis: turned 90 degrees about y, it points along -z.
  EXPECT_NEAR(glm::length(b[0].rotation[0] - glm::vec3(0, 0, -1)), 0.0f, 1e-5f);
  EXPECT_EQ(b[1].id, 7);
  const HeadPose h = head_of(b[0], glm::scale(glm::mat4(1.0f), glm::vec3(0.001f)));
  EXPECT_NEAR(glm::length(h.position - glm::vec3(0.1f, 1.7f, -0.25f)), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::length(h.right - glm::vec3(0, 0, -1)), 0.0f, 1e-5f);

  for (const char* bad : {"6d 1 [0 1.0][1 2 3][1 0 0 0 1 0 0 0 1]", "6d 1 [0 1.0][1 2 nan 0 0 0][1 0 0 0 1 0 0 0 1]",
                          "6d 2 [0 1.0][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]", "6d x", "6d 1 [0 1.0][1 2 3 0 0 0][1 0 0",
                          // body ids no int holds, or not whole numbers: once an undefined conversion
                          "6d 1 [1e10 1.0][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]", "6d 1 [-3 1.0][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]",
                          "6d 1 [2.5 1.0][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]", "6d 1 [nan 1.0][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]"}) {
    EXPECT_THROW(parse_dtrack(bad), Error) << bad;
  }
  EXPECT_TRUE(parse_dtrack("fr 1\n3d 1 [0 1.0][1 2 3]\n").empty());
}

TEST(Tracker, BadHeadPosesAreNamed) {
  const WallConfig wall = load_wall(test::kCave3Wall);
  EXPECT_EQ(head_problem(wall, wall.head), "");
  HeadPose h = wall.head;
  h.position.x = std::nanf("");
  EXPECT_EQ(head_problem(wall, h), "is not finite");
  h = wall.head;
  h.position = wall.screens[0].screen.lower_left + 0.5f * (wall.screens[0].screen.lower_right -
                                                            wall.screens[0].screen.lower_left);  // in its plane
  EXPECT_NE(head_problem(wall, h).find("gives view"), std::string::npos) << head_problem(wall, h);
  h = wall.head;
  h.position += glm::vec3(1000.0f, 0, 0);
  EXPECT_NE(head_problem(wall, h).find("from the screens' centre"), std::string::npos);
}

TEST(Tracker, AListenerKeepsTheNewestGoodPoseAndRefusesTheRest) {
  const WallConfig wall = load_wall(test::kCave3Wall);
  std::ostringstream log;
  TrackerListener listener("udp://127.0.0.1:0", 3, wall.tracker_to_room, wall, log);
  ASSERT_GT(listener.port(), 0);
  auto wait_for = [&](auto done) {
    for (int i = 0; i < 500 && !done(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return done();
  };
  const glm::vec3 at = wall.head.position * 1000.0f;
  send_udp(listener.port(), datagram(3, at + glm::vec3(50, 0, 0), 0));
  ASSERT_TRUE(wait_for([&] { return listener.latest().has_value(); }));
  EXPECT_NEAR(glm::length(listener.latest()->second.position - (wall.head.position + glm::vec3(0.05f, 0, 0))), 0.0f,
              1e-4f);
  const std::uint64_t first = listener.latest()->first;
  send_udp(listener.port(), "6d 1 [3 1.0][1 2");                   // malformed
  send_udp(listener.port(), datagram(3, at + glm::vec3(1e7f, 0, 0), 0));  // beyond the room
  send_udp(listener.port(), datagram(4, at, 0));                   // another body: not the head
  ASSERT_TRUE(wait_for([&] { return listener.refused() >= 2; })) << log.str();
  EXPECT_EQ(listener.latest()->first, first) << "a refused pose was taken";
  EXPECT_NE(log.str().find("does not parse"), std::string::npos) << log.str();
  EXPECT_NE(log.str().find("from the screens' centre"), std::string::npos) << log.str();
  send_udp(listener.port(), datagram(3, at - glm::vec3(50, 0, 0), 0));
  ASSERT_TRUE(wait_for([&] { return listener.latest()->first > first; }));
  EXPECT_NEAR(listener.latest()->second.position.x, wall.head.position.x - 0.05f, 1e-4f);
}

// DTrack is not authenticated: listening beyond loopback is the user's explicit choice.
TEST(Tracker, EveryInterfaceOrAnotherAddressNeedsAllowRemote) {
  const WallConfig wall = load_wall(test::kCave3Wall);
  std::ostringstream log;
  for (const char* endpoint : {"udp://:0", "udp://*:0", "udp://0.0.0.0:0"}) {
    try {
      TrackerListener listener(endpoint, 3, wall.tracker_to_room, wall, log);
      ADD_FAILURE() << endpoint << " listened without --allow-remote";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--allow-remote"), std::string::npos) << e.what();
    }
    TrackerListener allowed(endpoint, 3, wall.tracker_to_room, wall, log, true);
    EXPECT_GT(allowed.port(), 0) << endpoint;
  }
  // The owner refuses it at start, in one line.
  test::TempDir tmp;
  const auto r = test::run_process({SPLITRAY_INTERACT_NODE, "--wall", test::kCave3Wall, "--publish",
                                    "ipc://" + tmp.file("bus"), "--size", "16x16", "--tracker", "udp://:0"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("listens on every interface"), std::string::npos) << r.err;
}

// A flood of distinct bad datagrams (each names its own bad value) is logged a bounded
// number of times: it was a line each, and a linear search of all said before.
TEST(Tracker, AFloodOfDistinctBadDatagramsIsLoggedBoundedly) {
  const WallConfig wall = load_wall(test::kCave3Wall);
  std::ostringstream log;
  std::uint64_t refused = 0;
  {
    TrackerListener listener("udp://127.0.0.1:0", 3, wall.tracker_to_room, wall, log);
    for (int i = 0; i < 2000; ++i)
      send_udp(listener.port(), "6d 1 [" + std::to_string(i) + ".5 1.0][1 2 3 0 0 0][1 0 0 0 1 0 0 0 1]");
    // UDP may drop some under load: wait for most, then stop the listener before reading.
    for (int i = 0; i < 500 && listener.refused() < 1000; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    refused = listener.refused();
  }
  EXPECT_GT(refused, protocol::SaidOnce::kMaxKinds);
  const std::string text = log.str();
  EXPECT_LE(std::count(text.begin(), text.end(), '\n'), static_cast<long>(protocol::SaidOnce::kMaxKinds) + 1) << text;
  EXPECT_NE(text.find("the rest are counted, not logged"), std::string::npos) << text;
}

// The state owner publishes a new state for each good pose, its views' eyes at the head.
TEST(Tracker, TheStateOwnerFollowsTheTrackedHead) {
  test::TempDir tmp;
  const std::string bus = "ipc://" + tmp.file("bus");
  const int port = test::free_port();
  test::Background owner({SPLITRAY_INTERACT_NODE, "--wall", test::kCave3Wall, "--publish", bus, "--size",
                          "16x16", "--tracker", "udp://127.0.0.1:" + std::to_string(port), "--tracker-body",
                          "3"});
  for (int i = 0; i < 3000 && owner.err().find("tracking body 3") == std::string::npos && owner.running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_NE(owner.err().find("tracking body 3 on udp port " + std::to_string(port)), std::string::npos) << owner.err();
  protocol::SubscribeLink sub(bus);
  const WallConfig wall = load_wall(test::kCave3Wall);
  const glm::vec3 want = wall.head.position + glm::vec3(0.2f, 0.0f, 0.0f);
  const protocol::Limits limits = protocol::limits_for(demo_scene());
  bool seen = false;
  for (int i = 0; i < 400 && !seen; ++i) {
    send_udp(port, datagram(3, want * 1000.0f, 0));
    const auto r = sub.receive(std::chrono::milliseconds(20));
    if (!r) continue;
    const protocol::Message msg = protocol::decode(r->bytes, limits, r->owner);
    if (const auto* s = std::get_if<protocol::ViewStateMsg>(&msg))
      seen = !s->views.empty() &&
             glm::length(s->views[0].camera.eye - (want - 0.5f * wall.eye_separation * glm::vec3(1, 0, 0))) < 1e-3f;
  }
  EXPECT_TRUE(seen) << owner.err();
  owner.signal(SIGTERM);
  EXPECT_EQ(owner.wait(30.0), 0) << owner.err();
}

// With the owner's --curve-keys the state bus authenticates: a view with the owner's
// public key gets the states, a subscriber without it gets nothing.
// Messages `sub` receives within `ms`; with `first`, it stops at the first (a subscriber let
// in gets the state repeated every 250 ms; under load its handshake may take seconds).
int received(protocol::SubscribeLink& sub, int ms, bool first = false) {
  int n = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
  while (std::chrono::steady_clock::now() < until && !(first && n > 0))
    n += sub.receive(std::chrono::milliseconds(50)).has_value();
  return n;
}

// A state owner with CURVE keys on its bus, and its log; `extra` options after them.
struct KeyedOwner {
  test::TempDir tmp;
  protocol::CurveKeys keys = protocol::make_curve_keys();
  std::string bus = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  std::unique_ptr<test::Background> node;
  explicit KeyedOwner(std::vector<std::string> extra = {}) {
    protocol::write_curve_keys(tmp.file("owner"), keys, true);
    std::vector<std::string> argv = {SPLITRAY_INTERACT_NODE, "--wall", test::kCave3Wall, "--publish", bus,
                                     "--size", "16x16", "--curve-keys", tmp.file("owner")};
    argv.insert(argv.end(), extra.begin(), extra.end());
    node = std::make_unique<test::Background>(argv);
    for (int i = 0; i < 3000 && node->err().find("state owner of") == std::string::npos && node->running(); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
};

TEST(Tracker, TheStateBusRefusesASubscriberWithoutTheKey) {
  KeyedOwner owner;
  ASSERT_NE(owner.node->err().find("state owner of"), std::string::npos) << owner.node->err();
  const protocol::CurveClient with_key{protocol::make_curve_keys(), owner.keys.public_key};
  protocol::SubscribeLink keyed(owner.bus, &with_key), plain(owner.bus);
  EXPECT_GT(received(keyed, 20000, true), 0) << owner.node->err();
  EXPECT_EQ(received(plain, 1500), 0);
  owner.node->signal(SIGTERM);
  EXPECT_EQ(owner.node->wait(30.0), 0) << owner.node->err();
}

// With --curve-allow only the views named get in: another key pair that knows the owner's
// public key is refused (it could otherwise say Ready for every view on the barrier).
TEST(Tracker, WithCurveAllowOnlyTheNamedViewsGetIn) {
  const protocol::CurveKeys view = protocol::make_curve_keys(), stranger = protocol::make_curve_keys();
  test::TempDir keys;
  protocol::write_curve_keys(keys.file("view.pub"), view, false);
  KeyedOwner owner({"--curve-allow", keys.file("view.pub")});
  ASSERT_NE(owner.node->err().find("state owner of"), std::string::npos) << owner.node->err();
  const protocol::CurveClient allowed{view, owner.keys.public_key}, other{stranger, owner.keys.public_key};
  protocol::SubscribeLink in(owner.bus, &allowed), out(owner.bus, &other);
  EXPECT_GT(received(in, 20000, true), 0) << owner.node->err();
  EXPECT_EQ(received(out, 1500), 0) << owner.node->err();
  owner.node->signal(SIGTERM);
  EXPECT_EQ(owner.node->wait(30.0), 0) << owner.node->err();
}

// A script's bad head would freeze every view: refused at start, naming the frame.
TEST(Tracker, AScriptsBadHeadIsRefusedBeforeAnythingIsPublished) {
  test::TempDir tmp;
  test::write_text(tmp.file("s.json"), R"({"frames": [{}, {"head": {"position": [0.3, 1.5, 1.5]}}]})");
  const auto r =
      test::run_process({SPLITRAY_INTERACT_NODE, "--wall", test::kCave3Wall, "--publish",
                         "ipc://" + tmp.file("bus"), "--script", tmp.file("s.json"), "--size", "16x16"},
                        {}, 60.0);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("frame 1: the head gives view"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("state owner of"), std::string::npos) << "it started publishing: " << r.err;
}

}  // namespace
}  // namespace splitray
