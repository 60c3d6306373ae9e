// CURVE on the ZeroMQ link: the right keys get through, every other client is refused
// and the refusal told once.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

#include <sys/stat.h>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/test_util.h"
#include "protocol/zmq_link.h"

namespace splitray::protocol {
namespace {

using namespace std::chrono_literals;

std::string endpoint() { return "tcp://127.0.0.1:" + std::to_string(test::free_port()); }

// Sends until the server gets it (the handshake takes a moment), for at most `seconds`.
bool delivered(RouterLink& server, DealerLink& client, double seconds, std::vector<std::string>* refusals = nullptr) {
  const std::vector<std::uint8_t> bytes = {1, 2, 3, 4};
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    client.send(bytes);
    if (auto r = server.receive(20ms)) return std::vector<std::uint8_t>(r->bytes.begin(), r->bytes.end()) == bytes;
  }
  (void)refusals;
  return false;
}

TEST(Curve, TheRightKeysGetThrough) {
  const CurveKeys server_keys = make_curve_keys(), client_keys = make_curve_keys();
  const std::string at = endpoint();
  const CurveServer server_side{server_keys, {client_keys.public_key}};
  RouterLink server(at, false, &server_side);
  const CurveClient client_side{client_keys, server_keys.public_key};
  DealerLink client(at, &client_side);
  EXPECT_TRUE(delivered(server, client, 10.0));
}

TEST(Curve, AnUnknownClientKeyIsRefusedAndLogged) {
  const CurveKeys server_keys = make_curve_keys(), allowed = make_curve_keys(), stranger = make_curve_keys();
  const std::string at = endpoint();
  std::vector<std::string> told;
  const CurveServer server_side{server_keys, {allowed.public_key}};
  RouterLink server(at, false, &server_side, [&](const std::string& why) { told.push_back(why); });
  const CurveClient client_side{stranger, server_keys.public_key};
  DealerLink client(at, &client_side);
  EXPECT_FALSE(delivered(server, client, 1.5));
  ASSERT_FALSE(told.empty());
  EXPECT_NE(told.front().find("unknown CURVE key"), std::string::npos) << told.front();
  EXPECT_EQ(told.size(), 1u);  // once, however often it tried
}

TEST(Curve, AClientWithoutCurveIsRefusedAndLogged) {
  const CurveKeys server_keys = make_curve_keys();
  const std::string at = endpoint();
  std::vector<std::string> told;
  const CurveServer server_side{server_keys, {}};
  RouterLink server(at, false, &server_side, [&](const std::string& why) { told.push_back(why); });
  DealerLink plain(at);
  EXPECT_FALSE(delivered(server, plain, 1.5));
  ASSERT_FALSE(told.empty());
  EXPECT_NE(told.front().find("handshake"), std::string::npos) << told.front();
  // A client with the wrong server key fails the same way.
  const CurveClient wrong{make_curve_keys(), make_curve_keys().public_key};
  DealerLink confused(at, &wrong);
  EXPECT_FALSE(delivered(server, confused, 1.0));
}

TEST(Curve, KeyFilesRoundTripAndBadOnesAreErrors) {
  test::TempDir dir;
  const CurveKeys keys = make_curve_keys();
  write_curve_keys(dir.file("k"), keys, true);
  write_curve_keys(dir.file("k.pub"), keys, false);
  const CurveKeys back = read_curve_keys(dir.file("k"));
  EXPECT_EQ(back.public_key, keys.public_key);
  EXPECT_EQ(back.secret_key, keys.secret_key);
  EXPECT_TRUE(read_curve_keys(dir.file("k.pub")).secret_key.empty());
  test::write_text(dir.file("bad"), "public not-a-key\n");
  EXPECT_THROW(read_curve_keys(dir.file("bad")), Error);
  test::write_text(dir.file("odd"), "private " + keys.secret_key + "\n");
  EXPECT_THROW(read_curve_keys(dir.file("odd")), Error);
  EXPECT_THROW(read_curve_keys(dir.file("missing")), Error);
}

// `--make-keys` never replaces a pair or writes through a link, and keeps the secret private.
TEST(Curve, MakeKeysRefusesWhatExistsAndKeepsTheSecretToItsOwner) {
  test::TempDir dir;
  auto make_keys = [&](const std::string& path) { return test::run_process({test::kPrecompute, "--make-keys", path}); };
  ASSERT_EQ(make_keys(dir.file("node")).exit_code, 0);
  struct stat st {};
  ASSERT_EQ(::stat(dir.file("node").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  const std::string secret = test::read_text(dir.file("node")), pub = test::read_text(dir.file("node.pub"));
  // Again: refused, both files as they were.
  auto r = make_keys(dir.file("node"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("exists"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(test::read_text(dir.file("node")), secret);
  EXPECT_EQ(test::read_text(dir.file("node.pub")), pub);
  // Only the .pub there, or a link where the secret would go: refused, nothing written.
  test::write_text(dir.file("other.pub"), "deployed\n");
  EXPECT_NE(make_keys(dir.file("other")).exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(dir.file("other")));
  EXPECT_EQ(test::read_text(dir.file("other.pub")), "deployed\n");
  test::write_text(dir.file("target"), "precious\n");
  std::filesystem::create_symlink(dir.file("target"), dir.file("linked"));
  EXPECT_NE(make_keys(dir.file("linked")).exit_code, 0);
  EXPECT_EQ(test::read_text(dir.file("target")), "precious\n");
  EXPECT_FALSE(std::filesystem::exists(dir.file("linked.pub")));
}

}  // namespace
}  // namespace splitray::protocol
