#pragma once
/// Helpers for the Modbus server tests: libmodbus clients (the PLC side) and raw sockets (for
/// malformed, partial and pipelined input) against a server on 127.0.0.1 and an ephemeral port.

#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "drivers/io/modbus_server.hpp"

namespace tribors::io::test {

/// Options for tests: ephemeral port, no idle timeout, four jobs.
inline ModbusServerOptions TestOptions() {
  ModbusServerOptions options;
  options.port = 0;
  options.idle_timeout_ms = 0;
  options.job_count = 4;
  return options;
}

struct ModbusDeleter {
  void operator()(modbus_t* ctx) const {
    modbus_close(ctx);
    modbus_free(ctx);
  }
};
using ModbusClient = std::unique_ptr<modbus_t, ModbusDeleter>;

/// A libmodbus client connected to 127.0.0.1:port with a 1 s response timeout; null when the
/// TCP connection failed.
inline ModbusClient Connect(int port, int unit = MODBUS_TCP_SLAVE) {
  ModbusClient client(modbus_new_tcp("127.0.0.1", port));
  if (!client) return client;
  modbus_set_response_timeout(client.get(), 1, 0);
  modbus_set_slave(client.get(), unit);
  if (modbus_connect(client.get()) != 0) client.reset();
  return client;
}

/// A blocking TCP socket connected to 127.0.0.1:port (closed on destruction); fd < 0 on error.
class RawSocket {
 public:
  /// `receive_buffer` > 0: SO_RCVBUF [bytes] set before connecting (a small TCP window).
  explicit RawSocket(int port, int receive_buffer = 0) {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (receive_buffer > 0)
      setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
      close(fd_);
      fd_ = -1;
    }
  }
  ~RawSocket() {
    if (fd_ >= 0) close(fd_);
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;
  [[nodiscard]] int fd() const { return fd_; }

  bool Send(const std::vector<std::uint8_t>& bytes) const {
    return send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) ==
           static_cast<ssize_t>(bytes.size());
  }
  /// Reads exactly `n` bytes unless `timeout_ms` passes or the peer closes first.
  std::vector<std::uint8_t> Receive(std::size_t n, int timeout_ms) const {
    std::vector<std::uint8_t> out(n);
    std::size_t got = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (got < n) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                            deadline - std::chrono::steady_clock::now())
                            .count();
      pollfd p{fd_, POLLIN, 0};
      if (left <= 0 || poll(&p, 1, static_cast<int>(left)) <= 0) break;
      const ssize_t r = recv(fd_, out.data() + got, n - got, 0);
      if (r <= 0) break;
      got += static_cast<std::size_t>(r);
    }
    out.resize(got);
    return out;
  }
  /// True when the peer closes the connection (EOF or reset) within `timeout_ms`.
  [[nodiscard]] bool WaitClosed(int timeout_ms) const {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    std::uint8_t byte[64];
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                            deadline - std::chrono::steady_clock::now())
                            .count();
      pollfd p{fd_, POLLIN, 0};
      if (left <= 0 || poll(&p, 1, static_cast<int>(left)) <= 0) return false;
      const ssize_t r = recv(fd_, byte, sizeof byte, 0);
      if (r <= 0) return true;
    }
  }

 private:
  int fd_ = -1;
};

/// A Modbus TCP ADU: MBAP (transaction id, protocol 0, length) + unit + `pdu`.
inline std::vector<std::uint8_t> Adu(std::uint16_t transaction, std::uint8_t unit,
                                     const std::vector<std::uint8_t>& pdu) {
  const auto length = static_cast<std::uint16_t>(pdu.size() + 1);
  std::vector<std::uint8_t> adu(7 + pdu.size());
  adu[0] = static_cast<std::uint8_t>(transaction >> 8);
  adu[1] = static_cast<std::uint8_t>(transaction & 0xFF);
  adu[4] = static_cast<std::uint8_t>(length >> 8);
  adu[5] = static_cast<std::uint8_t>(length & 0xFF);
  adu[6] = unit;
  std::copy(pdu.begin(), pdu.end(), adu.begin() + 7);
  return adu;
}

/// PDU of function 03/04/06: function, two big-endian u16.
inline std::vector<std::uint8_t> Pdu(std::uint8_t function, std::uint16_t a, std::uint16_t b) {
  return {function, static_cast<std::uint8_t>(a >> 8), static_cast<std::uint8_t>(a & 0xFF),
          static_cast<std::uint8_t>(b >> 8), static_cast<std::uint8_t>(b & 0xFF)};
}

/// Polls `done` every millisecond until it holds or `timeout_ms` passes.
inline bool WaitUntil(const std::function<bool()>& done, int timeout_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

inline double ElapsedMs(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since)
      .count();
}

}  // namespace tribors::io::test
