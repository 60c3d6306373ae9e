// The peer session's rules (protocol/peer.h) on a made-up clock: when hello is said again,
// when a heartbeat is due, when a peer is silent or has never answered, the credit cap,
// and what is logged once. And a frame's sent_ns stamped when it leaves.
#include <cstring>
#include <algorithm>
#include <sstream>

#include <gtest/gtest.h>

#include "core/precompute.h"
#include "core/scene_builders.h"
#include "protocol/messages.h"
#include "protocol/peer.h"
#include "protocol/transport.h"

namespace splitray::protocol {
namespace {

using namespace std::chrono_literals;

// The made-up clock's start: any time point will do.
const PeerClock::time_point t0 = PeerClock::time_point{} + 1000s;

TEST(PeerSession, EveryIsDueFirstThenOncePerPeriod) {
  Every every(250ms);
  EXPECT_TRUE(every.due(t0));
  EXPECT_FALSE(every.due(t0));
  EXPECT_FALSE(every.due(t0 + 249ms));
  EXPECT_TRUE(every.due(t0 + 250ms));
  EXPECT_FALSE(every.due(t0 + 499ms));
  // Done out of turn: the next is a period after that.
  every.done(t0 + 600ms);
  EXPECT_FALSE(every.due(t0 + 849ms));
  EXPECT_TRUE(every.due(t0 + 850ms));
}

TEST(PeerSession, HelloIsSaidAgainUntilTheSessionOpens) {
  PeerSession s(t0);
  EXPECT_TRUE(s.hello_due(t0));
  EXPECT_FALSE(s.hello_due(t0 + kHelloRepeat - 1ms));
  EXPECT_TRUE(s.hello_due(t0 + kHelloRepeat));
  s.open();
  EXPECT_TRUE(s.is_open());
  EXPECT_FALSE(s.hello_due(t0 + 10 * kHelloRepeat));
  // The peer restarted: hello again, said out of turn, then repeated from there.
  s.close();
  s.hello_sent(t0 + 10 * kHelloRepeat + 1ms);
  EXPECT_FALSE(s.hello_due(t0 + 11 * kHelloRepeat));
  EXPECT_TRUE(s.hello_due(t0 + 11 * kHelloRepeat + 1ms));
}

TEST(PeerSession, HeartbeatsCountUpAndCarryTheClock) {
  Heartbeats beats;
  const auto first = beats.due(t0);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->seq, 1u);
  EXPECT_EQ(first->sent_ns, std::uint64_t{1000} * 1000 * 1000 * 1000);
  EXPECT_FALSE(beats.due(t0 + kHeartbeatInterval - 1ms));
  const auto second = beats.due(t0 + kHeartbeatInterval);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->seq, 2u);
  EXPECT_EQ(second->sent_ns - first->sent_ns, std::uint64_t{250} * 1000 * 1000);
}

TEST(PeerSession, APeerSilentForLongerThanTheLimitIsGoneOnce) {
  PeerSession s(t0);
  s.open();
  EXPECT_FALSE(s.silent(t0 + kPeerSilence));
  EXPECT_FALSE(s.gone(t0 + kPeerSilence));
  s.heard(t0 + 2s);
  EXPECT_FALSE(s.gone(t0 + 2s + kPeerSilence));
  EXPECT_TRUE(s.silent(t0 + 2s + kPeerSilence + 1ms));
  EXPECT_TRUE(s.gone(t0 + 2s + kPeerSilence + 1ms));
  EXPECT_FALSE(s.is_open());
  EXPECT_FALSE(s.gone(t0 + 10s));  // said once: closed already
  // Closed, it says hello again.
  EXPECT_TRUE(s.hello_due(t0 + 10s));
}

TEST(PeerSession, NoAnswerSinceTheStartIsSaidOnce) {
  PeerSession never(t0);
  EXPECT_FALSE(never.unanswered(t0 + kPeerSilence));
  EXPECT_TRUE(never.unanswered(t0 + kPeerSilence + 1ms));
  EXPECT_FALSE(never.unanswered(t0 + 2 * kPeerSilence));

  // Once answered, never: not even after the peer went away again.
  PeerSession answered(t0);
  answered.open();
  answered.close();
  EXPECT_FALSE(answered.unanswered(t0 + 2 * kPeerSilence));
}

TEST(PeerSession, CreditIsCappedAndSpentOneFrameAtATime) {
  PeerSession s(t0);
  EXPECT_FALSE(s.has_credit());
  s.grant(1);
  EXPECT_EQ(s.credit(), 1u);
  s.spend();
  EXPECT_FALSE(s.has_credit());
  s.spend();  // none left: stays at none
  EXPECT_EQ(s.credit(), 0u);
  s.grant(kMaxCredit - 1);
  s.grant(5);
  EXPECT_EQ(s.credit(), kMaxCredit);
  s.grant(0xffffffffu);  // no wrap-around
  EXPECT_EQ(s.credit(), kMaxCredit);
}

TEST(PeerSession, TheFirstLineOfEachKindIsSaidOnce) {
  std::ostringstream log;
  SaidOnce said(log, "node");
  EXPECT_TRUE(said.say("a", "first a"));
  EXPECT_FALSE(said.say("a", "second a"));
  EXPECT_TRUE(said.say("b", "first b"));
  said.dropped(DecodeError(DecodeError::Kind::Malformed, "not a message"));
  said.dropped(DecodeError(DecodeError::Kind::Malformed, "another"));
  said.dropped(DecodeError(DecodeError::Kind::Oversized, "too big"));
  EXPECT_EQ(log.str(),
            "node: first a\n"
            "node: first b\n"
            "node: dropped a message: malformed: not a message (more of this kind are counted, not logged)\n"
            "node: dropped a message: oversized: too big (more of this kind are counted, not logged)\n");
  EXPECT_EQ(said.unsaid(), 2u);
}

// A kind that holds the bad value (a flood of distinct bad datagrams or messages) is said
// at most kMaxKinds times in all, then counted: the log and the memory stay bounded.
TEST(PeerSession, DistinctKindsWithoutEndAreSaidABoundedNumberOfTimes) {
  std::ostringstream log;
  SaidOnce said(log, "node");
  int lines_said = 0;
  for (int i = 0; i < 100000; ++i) lines_said += said.say("bad value " + std::to_string(i), "bad value " + std::to_string(i));
  EXPECT_EQ(lines_said, static_cast<int>(SaidOnce::kMaxKinds));
  const std::string text = log.str();
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), static_cast<long>(SaidOnce::kMaxKinds) + 1) << text;
  EXPECT_NE(text.find("the rest are counted, not logged"), std::string::npos);
  EXPECT_EQ(said.unsaid(), 100000u - SaidOnce::kMaxKinds);
  EXPECT_FALSE(said.say("bad value 0", "again"));  // a kind said before stays said
}

TEST(PeerSession, AFrameIsStampedWhenItLeaves) {
  Scene scene(demo_scene());
  const Limits limits = limits_for(scene.desc());
  const auto g = precompute(scene, scene.camera(), 16, 9, 1, {});
  std::vector<std::uint8_t> bytes = encode_frame(*g, 5, 0, Compression::Lz4, 2.0f, 1000, {}, 0);
  const std::vector<std::uint8_t> before = bytes;
  ASSERT_TRUE(stamp_sent(bytes, 123456789012345u));
  const FrameMsg f = std::get<FrameMsg>(decode(bytes, limits));
  EXPECT_EQ(f.sent_ns, 123456789012345u);
  EXPECT_EQ(f.state_version, 5u);
  EXPECT_EQ(f.compute_ms, 2.0f);
  // Only the field's 8 bytes changed.
  ASSERT_EQ(bytes.size(), before.size());
  int changed = 0;
  for (std::size_t i = 0; i < bytes.size(); ++i) changed += bytes[i] != before[i];
  EXPECT_GT(changed, 0);
  EXPECT_LE(changed, 8);

  // Not a frame, or a frame without the field: left as it is.
  std::vector<std::uint8_t> beat = encode(Heartbeat{1, 2});
  const std::vector<std::uint8_t> beat_before = beat;
  EXPECT_FALSE(stamp_sent(beat, 99));
  EXPECT_EQ(beat, beat_before);
  std::vector<std::uint8_t> unstamped = encode_frame(*g, 5, 0, Compression::Lz4, 2.0f, 0);
  EXPECT_FALSE(stamp_sent(unstamped, 99));
  std::vector<std::uint8_t> junk{1, 2, 3};
  EXPECT_FALSE(stamp_sent(junk, 99));
}

TEST(PeerSession, TransportNamesAreThoseOfStatsJson) {
  EXPECT_STREQ(to_string(Transport::Self), "self");
  EXPECT_STREQ(to_string(Transport::Tcp), "tcp");
  EXPECT_STREQ(to_string(Transport::Ipc), "ipc");
  EXPECT_STREQ(to_string(Transport::Shm), "shm");
  EXPECT_EQ(link_transport("ipc:///tmp/x"), Transport::Ipc);
  EXPECT_EQ(link_transport("tcp://127.0.0.1:5555"), Transport::Tcp);
}

}  // namespace
}  // namespace splitray::protocol
