#pragma once
/// Modbus TCP server for the PLC (libmodbus for the protocol, our own non-blocking socket loop).
///
/// Register map (0-based protocol addresses; the full table with bit meanings is in
/// config/modbus-registers.md and the README). Status lives in read-only INPUT registers and is
/// mirrored into HOLDING registers at kHoldingMirrorBase + address for PLCs that read only
/// holding registers. Control is in holding registers 0-1.
///
///   Holding (read/write by the PLC)
///     0   control bits: 0 trigger enable, 1 trigger (rising edge), 2 result ack (rising edge),
///         3 clear error (rising edge); other bits must be 0 (exception 03)
///     1   job (model) select, 0 .. job_count-1 (else exception 03)
///     100..199  mirror of input registers 0..99 (read-only: writes get exception 02)
///   Input (read-only)
///     0   status bits: 0 ready, 1 trigger ack, 2 busy, 3 result valid, 4 pass, 5 reject,
///         6 error, 7 online, 8 trigger enabled
///     1   heartbeat (u16, wraps)
///     2-3 acquisition id (u32)       4-5 result id (u32)
///     6   result code (ResultCode)   7 reject reason (RejectReason)   8 error code (ErrorCode)
///     9   active job
///     10-21 pose float32 x, y, z [mm], rx, ry, rz [deg] (two registers each, word order per
///           options)
///     22-33 pose int32 x, y, z [um], rx, ry, rz [mdeg]
///     34-35 score float32 [0, 1]     36 score u16 [1/10000]
///     37  lines matched              38-39 processing time u32 [us]
///     40  view class                 41 object
///     42-43 missed triggers u32      44-45 frames u32
///     46  pose sigma u16 [1/100 px]  47 edge contrast u16 [1/10 grey level]
///     48-99 reserved (read as 0)
///   Trigger ack (status bit 1) is set while the PLC's trigger bit is high and the loop has
///   taken that trigger (CellStatus::triggers_taken == ControlInbox::modbus_triggers).
///
/// Threads: one server thread owns the libmodbus context, the listening socket and all client
/// sockets (libmodbus contexts are not thread-safe; nobody else touches them). Clients are
/// served from non-blocking sockets with per-client receive buffers: a request is handed to
/// libmodbus only once its MBAP header says it is complete, so a silent, slow or half-sending
/// client never holds up the others; a client whose socket cannot take a reply is dropped. The
/// recognition loop is decoupled by CellState (SeqLock snapshot + atomics). Nothing is
/// allocated per request after Start().

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "drivers/io/cell_state.hpp"

namespace tribors::io {

namespace reg {
// Holding registers.
inline constexpr int kControl = 0;
inline constexpr int kJobSelect = 1;
inline constexpr int kHoldingWritableCount = 2;
inline constexpr int kHoldingMirrorBase = 100;
inline constexpr int kHoldingCount = 200;
// Control bits (holding 0).
inline constexpr std::uint16_t kCtlTriggerEnable = 1U << 0;
inline constexpr std::uint16_t kCtlTrigger = 1U << 1;
inline constexpr std::uint16_t kCtlResultAck = 1U << 2;
inline constexpr std::uint16_t kCtlClearError = 1U << 3;
inline constexpr std::uint16_t kCtlAllBits = 0x000F;
// Input registers.
inline constexpr int kStatus = 0;
inline constexpr int kHeartbeat = 1;
inline constexpr int kAcquisitionId = 2;
inline constexpr int kResultId = 4;
inline constexpr int kResultCode = 6;
inline constexpr int kRejectReason = 7;
inline constexpr int kErrorCode = 8;
inline constexpr int kActiveJob = 9;
inline constexpr int kPoseFloat = 10;
inline constexpr int kPoseInt = 22;
inline constexpr int kScoreFloat = 34;
inline constexpr int kScoreU16 = 36;
inline constexpr int kLinesMatched = 37;
inline constexpr int kProcessingUs = 38;
inline constexpr int kViewClass = 40;
inline constexpr int kObject = 41;
inline constexpr int kMissedTriggers = 42;
inline constexpr int kFrames = 44;
inline constexpr int kPoseSigma = 46;
inline constexpr int kEdgeContrast = 47;
/// Inputs 0 .. kResultRegisters - 1 hold one result: read them in one request.
inline constexpr int kResultRegisters = 48;
inline constexpr int kInputCount = 100;
// Status bits (input 0).
inline constexpr std::uint16_t kStReady = 1U << 0;
inline constexpr std::uint16_t kStTriggerAck = 1U << 1;
inline constexpr std::uint16_t kStBusy = 1U << 2;
inline constexpr std::uint16_t kStResultValid = 1U << 3;
inline constexpr std::uint16_t kStPass = 1U << 4;
inline constexpr std::uint16_t kStReject = 1U << 5;
inline constexpr std::uint16_t kStError = 1U << 6;
inline constexpr std::uint16_t kStOnline = 1U << 7;
inline constexpr std::uint16_t kStTriggerEnabled = 1U << 8;
}  // namespace reg

enum class WordOrder : std::uint8_t {
  kHighFirst,  ///< "high_first": most significant word at the lower address (ABCD; Modbus habit)
  kLowFirst,   ///< "low_first": least significant word first (CDAB; many Siemens/Schneider PLCs)
};

/// Writes the input register image for `status` (kInputCount registers). Pure function.
/// `trigger_bit_high` and `triggers_requested` come from the server's control state (trigger ack).
void EncodeInputRegisters(const CellStatus& status, std::uint16_t heartbeat, bool trigger_bit_high,
                          std::uint32_t triggers_requested, WordOrder order,
                          std::uint16_t out[reg::kInputCount]);

struct ModbusServerOptions {
  std::string listen_address = "127.0.0.1";  ///< IPv4 address to bind ("0.0.0.0" = all)
  int port = 1502;                           ///< TCP port; 0 = an ephemeral port (tests)
  int max_clients = 8;                       ///< simultaneous connections; more are refused
  /// IPv4 addresses or CIDR blocks ("192.168.0.10", "10.0.0.0/24"); empty = everyone.
  std::vector<std::string> allowed_clients;
  WordOrder word_order = WordOrder::kHighFirst;
  int unit_id = 255;            ///< 0-255; 255 or 0 in a request are always accepted (TCP habit)
  int idle_timeout_ms = 60000;  ///< close a connection silent this long; 0 = never
  int job_count = 1;            ///< valid job select values are 0 .. job_count-1
  bool IsValid(std::string* error) const;
};

/// Counters since Start(), readable from any thread.
struct ModbusStats {
  std::uint64_t requests = 0;     ///< complete requests answered (incl. exceptions)
  std::uint64_t exceptions = 0;   ///< exception replies sent
  std::uint64_t malformed = 0;    ///< frames dropped as malformed (connection closed)
  std::uint64_t connections = 0;  ///< connections accepted
  std::uint64_t refused = 0;      ///< connections refused (limit or allowlist)
  std::uint64_t dropped = 0;      ///< connections closed by us (malformed, stuck, idle)
  int clients = 0;                ///< connected now
};

/// The request path of one connection, without the server's sockets, poll loop and thread: MBAP
/// framing of the bytes a client sent, the checks (exception codes in the Modbus spec's order),
/// the writes to the PLC inbox, the register image and the replies (libmodbus, sent on `fd`, a
/// connected stream socket). ModbusServer runs one of these on its thread; tests and the fuzz
/// target (tests/fuzz/modbus_fuzz.cpp) drive it directly over a socketpair. Not thread-safe.
/// Nothing is allocated per request after Init().
class ModbusRequestHandler {
 public:
  /// What Consume() did with a connection's bytes.
  enum class Outcome : std::uint8_t {
    kOk,           ///< every complete ADU answered; the rest (if any) waits for more bytes
    kMalformed,    ///< an MBAP header with protocol id != 0 or length outside 2..254: drop
    kReplyFailed,  ///< a reply could not be sent (the socket is full or gone): drop
  };
  /// Largest Modbus TCP ADU [bytes]: the per-connection buffer size Consume() needs.
  static constexpr std::size_t kMaxAduBytes = 260;

  /// `options` are copied and used as given (validate them first); `state` must outlive the
  /// handler.
  ModbusRequestHandler(const ModbusServerOptions& options, CellState& state);
  ~ModbusRequestHandler();
  ModbusRequestHandler(const ModbusRequestHandler&) = delete;
  ModbusRequestHandler& operator=(const ModbusRequestHandler&) = delete;

  /// Allocates the libmodbus context (`port` only names it) and the register mapping, resets the
  /// control state and the counters. 0 or -errno with `reason` set.
  int Init(int port, std::string* reason);
  /// Frees what Init() allocated (does not close `fd`s passed to Consume()). Idempotent.
  void Release();

  /// Answers, in order, every complete ADU at the start of `buffer[0, *length)` (writing each
  /// reply to `fd`) and moves the incomplete rest to the front (*length becomes its size, less
  /// than one ADU). `buffer` holds at most kMaxAduBytes bytes.
  Outcome Consume(int fd, std::uint8_t* buffer, std::size_t* length);

  /// Counters since Init() (ModbusStats' meaning), readable from any thread.
  [[nodiscard]] std::uint64_t requests() const;
  [[nodiscard]] std::uint64_t exceptions() const;
  [[nodiscard]] std::uint64_t malformed() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class ModbusServer {
 public:
  /// `state` must outlive the server.
  ModbusServer(const ModbusServerOptions& options, CellState& state);
  ~ModbusServer();  ///< Stop()s
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  /// Validates the options, binds, allocates everything and starts the server thread.
  /// 0 or -errno; reason() names the address/port/option on failure.
  int Start();
  /// Stops the thread and closes every socket (returns within ~100 ms). Idempotent.
  void Stop();
  [[nodiscard]] const char* reason() const;
  /// The bound port (useful with port 0). Valid after a successful Start().
  [[nodiscard]] int port() const;
  [[nodiscard]] ModbusStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tribors::io
