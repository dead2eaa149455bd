// The Modbus server's socket loop: malformed frames, stalled and silent clients, pipelining,
// connection limit, allowlist, idle timeout, Stop(), clients that vanish or never read, and
// concurrent clients.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include "drivers/io/modbus_server.hpp"
#include "tests/drivers/modbus/modbus_test_support.hpp"

namespace tribors::io {
namespace {

using test::Adu;
using test::Connect;
using test::ElapsedMs;
using test::ModbusClient;
using test::Pdu;
using test::RawSocket;
using test::TestOptions;
using test::WaitUntil;
using Clock = std::chrono::steady_clock;

constexpr int kCloseWaitMs = 1000;  ///< [ms] generous bound for "the server closed us"

class ModbusConnectionsTest : public ::testing::Test {
 protected:
  void Start(const ModbusServerOptions& options) {
    server_ = std::make_unique<ModbusServer>(options, state_);
    ASSERT_EQ(server_->Start(), 0) << server_->reason();
  }
  /// True when `client` reads the status register.
  static bool Works(modbus_t* client) {
    std::uint16_t value = 0;
    return modbus_read_input_registers(client, reg::kStatus, 1, &value) == 1;
  }

  CellState state_;
  std::unique_ptr<ModbusServer> server_;
};

struct BadHeader {
  std::vector<std::uint8_t> header;
  const char* what;
};

TEST_F(ModbusConnectionsTest, MalformedMbapDropsOnlyThatClient) {
  Start(TestOptions());
  ModbusClient good = Connect(server_->port());
  ASSERT_TRUE(good);
  const BadHeader cases[] = {
      {{0, 1, 0, 1, 0, 6, 255, 4, 0, 0, 0, 1}, "protocol id 1"},
      {{0, 1, 0, 0, 0, 0, 255}, "length 0"},
      {{0, 1, 0, 0, 0, 1, 255}, "length 1"},
      {{0, 1, 0, 0, 0, 255, 255}, "length 255"},
      {{0, 1, 0, 0, 0xFF, 0xFF, 255}, "length 65535"},
  };
  std::uint64_t expected = 0;
  for (const BadHeader& c : cases) {
    RawSocket bad(server_->port());
    ASSERT_GE(bad.fd(), 0);
    ASSERT_TRUE(bad.Send(c.header)) << c.what;
    EXPECT_TRUE(bad.WaitClosed(kCloseWaitMs)) << c.what;
    ++expected;
    EXPECT_TRUE(WaitUntil([&] { return server_->stats().malformed == expected; }, 1000)) << c.what;
    EXPECT_TRUE(Works(good.get())) << c.what;
  }
  EXPECT_EQ(server_->stats().dropped, expected);
}

TEST_F(ModbusConnectionsTest, LongestFramesAreAnsweredNotDropped) {
  Start(TestOptions());
  RawSocket raw(server_->port());
  ASSERT_GE(raw.fd(), 0);
  // Write of 123 registers, the longest request there is: length field 253, 259 bytes. The
  // address range is not writable, so the answer is exception 02.
  std::vector<std::uint8_t> pdu = {0x10, 0, 0, 0, 123, 246};
  pdu.resize(pdu.size() + 246, 0);
  const std::vector<std::uint8_t> longest = Adu(9, 255, pdu);
  ASSERT_EQ(longest.size(), 259U);
  // Length field 254 (260 bytes) passes the MBAP check but no function has such a PDU:
  // exception 03, still on the same connection.
  pdu.push_back(0);
  const std::vector<std::uint8_t> too_long = Adu(10, 255, pdu);
  ASSERT_EQ(too_long.size(), 260U);
  ASSERT_TRUE(raw.Send(longest));
  std::vector<std::uint8_t> reply = raw.Receive(9, 1000);
  ASSERT_EQ(reply.size(), 9U);
  EXPECT_EQ(reply[8], MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
  ASSERT_TRUE(raw.Send(too_long));
  reply = raw.Receive(9, 1000);
  ASSERT_EQ(reply.size(), 9U);
  EXPECT_EQ(reply[1], 10);
  EXPECT_EQ(reply[8], MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
  EXPECT_EQ(server_->stats().malformed, 0U);
}

TEST_F(ModbusConnectionsTest, SilentAndStalledClientsDoNotDelayOthers) {
  Start(TestOptions());
  RawSocket silent(server_->port());
  RawSocket staller(server_->port());
  ASSERT_GE(silent.fd(), 0);
  ASSERT_GE(staller.fd(), 0);
  const std::vector<std::uint8_t> request = Adu(5, 255, Pdu(0x04, reg::kStatus, 1));
  ASSERT_TRUE(staller.Send({request.begin(), request.begin() + 5}));  // half a header
  RawSocket staller2(server_->port());
  ASSERT_GE(staller2.fd(), 0);
  ASSERT_TRUE(staller2.Send({request.begin(), request.begin() + 9}));  // header, half a PDU
  ModbusClient plc = Connect(server_->port());
  ASSERT_TRUE(plc);
  double worst_ms = 0;
  for (int i = 0; i < 20; ++i) {
    const auto t0 = Clock::now();
    ASSERT_TRUE(Works(plc.get())) << modbus_strerror(errno);
    worst_ms = std::max(worst_ms, ElapsedMs(t0));
  }
  EXPECT_LT(worst_ms, 200.0);
  // The stalled requests are answered once they are complete.
  ASSERT_TRUE(staller.Send({request.begin() + 5, request.end()}));
  ASSERT_TRUE(staller2.Send({request.begin() + 9, request.end()}));
  EXPECT_EQ(staller.Receive(11, 1000).size(), 11U);
  EXPECT_EQ(staller2.Receive(11, 1000).size(), 11U);
  EXPECT_EQ(server_->stats().clients, 4);
}

TEST_F(ModbusConnectionsTest, PipelinedRequestsInOneWriteAreAllAnswered) {
  Start(TestOptions());
  RawSocket raw(server_->port());
  ASSERT_GE(raw.fd(), 0);
  std::vector<std::uint8_t> burst;
  for (const auto& adu :
       {Adu(1, 255, Pdu(0x04, reg::kStatus, 2)), Adu(2, 255, Pdu(0x06, reg::kControl, 1)),
        Adu(3, 255, Pdu(0x03, reg::kControl, 1)), Adu(4, 255, Pdu(0x04, 99, 2))})
    burst.insert(burst.end(), adu.begin(), adu.end());
  const std::vector<std::uint8_t> last = Adu(5, 255, Pdu(0x03, reg::kJobSelect, 1));
  burst.insert(burst.end(), last.begin(), last.begin() + 4);  // and a split fifth one
  ASSERT_TRUE(raw.Send(burst));
  // Replies in order: 7 + 1 + 1 + 4 (read 2), echo 12, 7 + 1 + 1 + 2, exception 9.
  const std::vector<std::uint8_t> replies = raw.Receive(13 + 12 + 11 + 9, 1000);
  ASSERT_EQ(replies.size(), 45U);
  EXPECT_EQ(replies[1], 1);
  EXPECT_EQ(replies[7], 0x04);
  EXPECT_EQ(replies[13 + 1], 2);
  EXPECT_EQ(replies[13 + 7], 0x06);
  EXPECT_EQ(replies[25 + 1], 3);
  EXPECT_EQ(replies[25 + 10], 1);  // the control value written by request 2
  EXPECT_EQ(replies[36 + 1], 4);
  EXPECT_EQ(replies[36 + 7], 0x84);
  EXPECT_EQ(replies[36 + 8], MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
  EXPECT_TRUE(state_.control.trigger_enable.load());
  ASSERT_TRUE(raw.Send({last.begin() + 4, last.end()}));
  const std::vector<std::uint8_t> fifth = raw.Receive(11, 1000);
  ASSERT_EQ(fifth.size(), 11U);
  EXPECT_EQ(fifth[1], 5);
  EXPECT_EQ(server_->stats().requests, 5U);
}

TEST_F(ModbusConnectionsTest, ConnectionLimitRefusesTheExtraClient) {
  ModbusServerOptions options = TestOptions();
  options.max_clients = 2;
  Start(options);
  ModbusClient a = Connect(server_->port());
  ModbusClient b = Connect(server_->port());
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(Works(a.get()) && Works(b.get()));  // both accepted
  RawSocket extra(server_->port());
  ASSERT_GE(extra.fd(), 0);
  EXPECT_TRUE(extra.WaitClosed(kCloseWaitMs));
  EXPECT_TRUE(WaitUntil([&] { return server_->stats().refused == 1; }, 1000));
  EXPECT_TRUE(Works(a.get()) && Works(b.get()));
  // A freed slot is available again.
  a.reset();
  ASSERT_TRUE(WaitUntil([&] { return server_->stats().clients == 1; }, 1000));
  ModbusClient c = Connect(server_->port());
  ASSERT_TRUE(c);
  EXPECT_TRUE(Works(c.get()));
  EXPECT_EQ(server_->stats().connections, 3U);
}

TEST_F(ModbusConnectionsTest, AllowlistRefusesLoopbackWhenOnlyTenSlashEightIsAllowed) {
  ModbusServerOptions options = TestOptions();
  options.allowed_clients = {"10.0.0.0/8"};
  Start(options);
  ModbusClient plc = Connect(server_->port());  // TCP connects (the kernel accepts it) ...
  ASSERT_TRUE(plc);
  EXPECT_FALSE(Works(plc.get()));  // ... but the server closes it at once
  EXPECT_EQ(server_->stats().refused, 1U);
  EXPECT_EQ(server_->stats().connections, 0U);
  EXPECT_EQ(state_.control.modbus_triggers.load(), 0U);

  server_->Stop();
  options.allowed_clients = {"10.0.0.0/8", "127.0.0.1"};
  Start(options);
  plc = Connect(server_->port());
  ASSERT_TRUE(plc);
  EXPECT_TRUE(Works(plc.get()));
}

TEST_F(ModbusConnectionsTest, IdleTimeoutClosesSilentClientsOnly) {
  ModbusServerOptions options = TestOptions();
  options.idle_timeout_ms = 200;
  Start(options);
  ModbusClient busy = Connect(server_->port());
  ASSERT_TRUE(busy);
  const auto t0 = Clock::now();
  RawSocket silent(server_->port());
  ASSERT_GE(silent.fd(), 0);
  std::atomic<bool> closed{false};
  std::atomic<double> closed_after_ms{0.0};
  std::thread watcher([&] {
    closed = silent.WaitClosed(2000);
    closed_after_ms = ElapsedMs(t0);
  });
  // The busy client talks every 50 ms for 500 ms and is never closed.
  for (int i = 0; i < 10; ++i) {
    EXPECT_TRUE(Works(busy.get())) << i;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  watcher.join();
  EXPECT_TRUE(closed.load());
  EXPECT_GE(closed_after_ms.load(), 200.0);
  EXPECT_LT(closed_after_ms.load(), 500.0);
  EXPECT_EQ(server_->stats().dropped, 1U);
  EXPECT_EQ(server_->stats().clients, 1);
}

TEST_F(ModbusConnectionsTest, StopIsQuickClosesClientsAndReleasesThePort) {
  Start(TestOptions());
  const int port = server_->port();
  ModbusClient plc = Connect(port);
  ASSERT_TRUE(plc);
  ASSERT_TRUE(Works(plc.get()));
  RawSocket silent(port);
  ASSERT_GE(silent.fd(), 0);
  const auto t0 = Clock::now();
  server_->Stop();
  EXPECT_LT(ElapsedMs(t0), 100.0);
  EXPECT_TRUE(silent.WaitClosed(kCloseWaitMs));
  EXPECT_FALSE(Works(plc.get()));
  RawSocket late(port);
  EXPECT_LT(late.fd(), 0);  // nobody listens: connection refused
  ModbusServerOptions options = TestOptions();
  options.port = port;
  ModbusServer again(options, state_);
  ASSERT_EQ(again.Start(), 0) << again.reason();
  EXPECT_EQ(again.port(), port);
  ModbusClient next = Connect(port);
  ASSERT_TRUE(next);
  EXPECT_TRUE(Works(next.get()));
}

TEST_F(ModbusConnectionsTest, ClientsThatVanishWithRepliesPendingDoNotHurtTheServer) {
  Start(TestOptions());
  std::vector<std::uint8_t> burst;
  for (int k = 0; k < 20; ++k) {
    const std::vector<std::uint8_t> adu = Adu(static_cast<std::uint16_t>(k), 255, Pdu(0x04, 0, 50));
    burst.insert(burst.end(), adu.begin(), adu.end());
  }
  for (int i = 0; i < 50; ++i) {
    {
      RawSocket gone(server_->port());
      ASSERT_GE(gone.fd(), 0);
      ASSERT_TRUE(gone.Send(burst));
    }  // closed at once: the server's replies hit a closed socket (RST, then EPIPE/ECONNRESET;
       // MSG_NOSIGNAL, so no SIGPIPE kills this process)
    ASSERT_TRUE(WaitUntil(
        [&] {
          const ModbusStats stats = server_->stats();
          return stats.connections == static_cast<std::uint64_t>(i + 1) && stats.clients == 0;
        },
        1000))
        << i;
  }
  EXPECT_GT(server_->stats().dropped, 0U);  // some replies could not be sent
  ModbusClient plc = Connect(server_->port());
  ASSERT_TRUE(plc);
  EXPECT_TRUE(Works(plc.get()));
}

TEST_F(ModbusConnectionsTest, ClientThatNeverReadsIsDroppedWhileOthersAreServed) {
  Start(TestOptions());
  RawSocket hog(server_->port(), 4096);
  ASSERT_GE(hog.fd(), 0);
  ModbusClient plc = Connect(server_->port());
  ASSERT_TRUE(plc);
  // Each 12-byte request asks for a 209-byte reply, never read: the server's send buffer fills
  // and the next reply cannot be sent.
  std::vector<std::uint8_t> burst;
  for (int i = 0; i < 64; ++i) {
    const std::vector<std::uint8_t> adu =
        Adu(static_cast<std::uint16_t>(i), 255, Pdu(0x04, 0, reg::kInputCount));
    burst.insert(burst.end(), adu.begin(), adu.end());
  }
  const auto t0 = Clock::now();
  bool dropped = false;
  std::size_t position = 0;
  while (!dropped && ElapsedMs(t0) < 10000) {
    // Non-blocking, so this thread never sits in send() holding the socket while the
    // server's ACKs arrive (a stalled exchange would look idle, not unsendable).
    // The burst is sent as an endless stream, so a partial send keeps the framing.
    const ssize_t sent = send(hog.fd(), burst.data() + position, burst.size() - position,
                              MSG_NOSIGNAL | MSG_DONTWAIT);
    if (sent > 0) position = (position + static_cast<std::size_t>(sent)) % burst.size();
    if (sent < 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    dropped = server_->stats().dropped == 1;
  }
  const ModbusStats stats = server_->stats();
  EXPECT_TRUE(dropped) << ElapsedMs(t0) << " ms, " << stats.requests << " requests, "
                       << stats.exceptions << " exceptions, " << stats.malformed << " malformed, "
                       << stats.clients << " clients";
  EXPECT_TRUE(Works(plc.get()));
  EXPECT_EQ(server_->stats().clients, 1);
}

TEST_F(ModbusConnectionsTest, TenClientsPollingConcurrentlyAreAllServed) {
  ModbusServerOptions options = TestOptions();
  options.max_clients = 16;
  Start(options);
  constexpr int kClients = 10;
  constexpr int kReads = 200;
  state_.heartbeat.store(7);
  std::atomic<int> ok{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kClients; ++t) {
    threads.emplace_back([&, t] {
      ModbusClient plc = Connect(server_->port());
      if (!plc) return;
      std::uint16_t registers[reg::kInputCount];
      for (int i = 0; i < kReads; ++i) {
        const int n = (t + i) % 2 == 0
                          ? modbus_read_input_registers(plc.get(), 0, reg::kInputCount, registers)
                          : modbus_read_registers(plc.get(), reg::kHoldingMirrorBase,
                                                  reg::kInputCount, registers);
        if (n == reg::kInputCount && registers[reg::kHeartbeat] == 7) ++ok;
      }
    });
  }
  for (std::thread& thread : threads)
    thread.join();
  EXPECT_EQ(ok.load(), kClients * kReads);
  EXPECT_EQ(server_->stats().requests, static_cast<std::uint64_t>(kClients * kReads));
  EXPECT_EQ(server_->stats().connections, static_cast<std::uint64_t>(kClients));
}

}  // namespace
}  // namespace tribors::io
