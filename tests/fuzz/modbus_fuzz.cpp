// Modbus TCP request handling: the bytes a client sends, through the server's request path
// (io::ModbusRequestHandler: MBAP framing, the checks, the writes to the PLC inbox, the register
// image and libmodbus' replies) without the server's sockets and thread; replies go to one end
// of a local socketpair and are read back from the other.
//
// Input: byte 0 selects the options (bit 0 word order, bits 1-2 the unit id, bits 3-7 seed how
// the stream is cut into recv()-sized chunks), bytes 1..28 are seven float32 published by the
// loop (pose x, y, z, rx, ry, rz and score: NaN, infinities and huge values reach the integer
// registers), the rest is the client's byte stream. Every complete, well-framed request must get
// exactly one well-framed reply with its transaction id; a malformed MBAP header ends the
// connection as the server would.
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "drivers/io/cell_state.hpp"
#include "drivers/io/modbus_server.hpp"

namespace {

using tribors::io::ModbusRequestHandler;

/// A connected pair of local stream sockets, non-blocking, for the whole process.
struct SocketPair {
  int server = -1, client = -1;
  SocketPair() {
    int fds[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0, fds) != 0)
      __builtin_trap();
    server = fds[0];
    client = fds[1];
  }
};

/// Reads every pending reply byte from the client end.
void Drain(int fd, std::vector<std::uint8_t>* out) {
  std::uint8_t chunk[4096];
  for (;;) {
    const ssize_t n = recv(fd, chunk, sizeof chunk, 0);
    if (n <= 0) break;
    out->insert(out->end(), chunk, chunk + n);
  }
}

std::uint16_t U16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static SocketPair pair;
  constexpr std::size_t kPrefix = 1 + 7 * 4;
  std::uint8_t prefix[kPrefix] = {};
  std::memcpy(prefix, data, size < kPrefix ? size : kPrefix);
  const std::uint8_t* stream = data + (size < kPrefix ? size : kPrefix);
  const std::size_t stream_size = size < kPrefix ? 0 : size - kPrefix;

  tribors::io::ModbusServerOptions options;
  options.job_count = 4;
  options.word_order =
      (prefix[0] & 1) != 0 ? tribors::io::WordOrder::kLowFirst : tribors::io::WordOrder::kHighFirst;
  static constexpr int kUnits[4] = {255, 1, 17, 0};
  options.unit_id = kUnits[(prefix[0] >> 1) & 3];
  std::uint32_t cut = prefix[0] >> 3;

  tribors::io::CellState state;
  tribors::io::CellStatus status;
  float values[7];
  std::memcpy(values, prefix + 1, sizeof values);
  status.ready = status.online = true;
  status.x_mm = values[0];
  status.y_mm = values[1];
  status.z_mm = values[2];
  status.rx_deg = values[3];
  status.ry_deg = values[4];
  status.rz_deg = values[5];
  status.score = values[6];
  status.result_id = 7;
  state.status.Store(status);

  ModbusRequestHandler handler(options, state);
  std::string reason;
  if (handler.Init(1502, &reason) != 0) __builtin_trap();

  // The server's per-connection buffer, fed in chunks as recv() might deliver them.
  std::uint8_t buffer[ModbusRequestHandler::kMaxAduBytes];
  std::size_t length = 0;
  std::vector<std::uint8_t> replies;
  std::vector<std::uint16_t> transactions;  // of the requests answered, in order
  ModbusRequestHandler::Outcome outcome = ModbusRequestHandler::Outcome::kOk;
  std::size_t at = 0;
  while (at < stream_size && outcome == ModbusRequestHandler::Outcome::kOk) {
    cut = cut * 1103515245u + 12345u;
    std::size_t n = 1 + (cut >> 16) % 300;
    n = std::min({n, stream_size - at, sizeof buffer - length});
    std::memcpy(buffer + length, stream + at, n);
    length += n;
    at += n;
    // Transaction ids of the complete ADUs Consume() is about to answer.
    for (std::size_t o = 0; length - o >= 7;) {
      const std::size_t field = U16(buffer + o + 4);
      if (U16(buffer + o + 2) != 0 || field < 2 || field > 254 || length - o < 6 + field) break;
      transactions.push_back(U16(buffer + o));
      o += 6 + field;
    }
    outcome = handler.Consume(pair.server, buffer, &length);
    // The rest of a good stream is less than one ADU, so the buffer has room for more bytes.
    if (outcome == ModbusRequestHandler::Outcome::kOk && length >= sizeof buffer) __builtin_trap();
    Drain(pair.client, &replies);
  }
  if (outcome == ModbusRequestHandler::Outcome::kReplyFailed) __builtin_trap();

  // Replies: one MBAP frame per answered request, same transaction id, protocol 0.
  std::size_t count = 0;
  for (std::size_t o = 0; o < replies.size(); ++count) {
    if (replies.size() - o < 8) __builtin_trap();
    const std::size_t field = U16(replies.data() + o + 4);
    if (U16(replies.data() + o + 2) != 0 || field < 2 || replies.size() - o < 6 + field)
      __builtin_trap();
    if (count >= transactions.size() || U16(replies.data() + o) != transactions[count])
      __builtin_trap();
    o += 6 + field;
  }
  if (count != handler.requests() || count != transactions.size()) __builtin_trap();
  return 0;
}
