// Modbus TCP server: our own poll() loop over non-blocking sockets, libmodbus only to build and
// send replies (modbus_reply / modbus_reply_exception on a socket set with modbus_set_socket).
//
// Request path (server thread, no allocation): recv into the client's fixed 260-byte buffer ->
// MBAP check (protocol id 0, length 2..254; else the client is dropped as malformed) -> once the
// ADU is complete: Check() decides the exception code exactly as the Modbus spec orders the
// checks (function 01 -> quantity/PDU length 03 -> address 02 -> value 03), so libmodbus is only
// handed requests it will answer normally (its own exception paths may sleep and flush the
// socket) -> writes are applied to the PLC inbox -> the register image is refreshed -> reply.
// Everything after the recv() is ModbusRequestHandler (no sockets of its own, no thread), which
// the fuzz target drives directly.
//
// SIGPIPE: libmodbus 3.1.6 sends with send(fd, ..., MSG_NOSIGNAL) on Linux (checked in the
// shipped libmodbus.so.5: flags 0x4000), and this file writes to no socket itself, so a vanished
// client yields EPIPE (client dropped), never a signal.
#include "drivers/io/modbus_server.hpp"

#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <bit>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>
#include <system_error>
#include <thread>

namespace tribors::io {

namespace {

constexpr int kPollTimeoutMs = 50;   ///< [ms] upper bound of one poll(): idle-timeout granularity
constexpr int kAcceptPauseMs = 100;  ///< [ms] stop polling the listener after EMFILE & co
constexpr std::size_t kMbapLength = 7;   ///< transaction id, protocol id, length, unit id
constexpr unsigned kMinLengthField = 2;  ///< unit id + function code
constexpr unsigned kMaxLengthField = MODBUS_TCP_MAX_ADU_LENGTH - 6;  ///< 254
static_assert(ModbusRequestHandler::kMaxAduBytes == MODBUS_TCP_MAX_ADU_LENGTH);

constexpr int kFcReadHolding = MODBUS_FC_READ_HOLDING_REGISTERS;
constexpr int kFcReadInput = MODBUS_FC_READ_INPUT_REGISTERS;
constexpr int kFcWriteSingle = MODBUS_FC_WRITE_SINGLE_REGISTER;
constexpr int kFcWriteMultiple = MODBUS_FC_WRITE_MULTIPLE_REGISTERS;
constexpr int kFcWriteAndRead = MODBUS_FC_WRITE_AND_READ_REGISTERS;

void PutU32(std::uint32_t value, WordOrder order, std::uint16_t* out) {
  const auto high = static_cast<std::uint16_t>(value >> 16);
  const auto low = static_cast<std::uint16_t>(value & 0xFFFFU);
  out[0] = order == WordOrder::kHighFirst ? high : low;
  out[1] = order == WordOrder::kHighFirst ? low : high;
}

void PutFloat(float value, WordOrder order, std::uint16_t* out) {
  PutU32(std::bit_cast<std::uint32_t>(value), order, out);
}

/// value * scale rounded to the nearest integer, saturated to int32; NaN -> 0.
std::int32_t ToFixed(float value, double scale) {
  const double scaled = std::round(static_cast<double>(value) * scale);
  if (std::isnan(scaled)) return 0;
  if (scaled >= static_cast<double>(INT32_MAX)) return INT32_MAX;
  if (scaled <= static_cast<double>(INT32_MIN)) return INT32_MIN;
  return static_cast<std::int32_t>(scaled);
}

void PutI32(std::int32_t value, WordOrder order, std::uint16_t* out) {
  PutU32(static_cast<std::uint32_t>(value), order, out);
}

/// value x per_unit, rounded, saturated at 65535; negative and NaN -> 0 (1/100 px, 1/10 grey).
std::uint16_t UnsignedFixedU16(float value, double per_unit) {
  if (!(value > 0.0F)) return 0;
  const double c = std::round(static_cast<double>(value) * per_unit);
  return c >= 65535.0 ? std::uint16_t{65535} : static_cast<std::uint16_t>(c);
}

/// Score [0, 1] in units of 1/10000, clamped; NaN -> 0.
std::uint16_t ScoreU16(float score) {
  if (!(score > 0.0F)) return 0;
  if (score >= 1.0F) return 10000;
  return static_cast<std::uint16_t>(std::lround(static_cast<double>(score) * 10000.0));
}

std::uint16_t U16(const std::uint8_t* bytes) {
  return static_cast<std::uint16_t>((bytes[0] << 8) | bytes[1]);
}

/// An allowlist entry: peers whose address & mask == network are allowed (host byte order).
struct AllowRule {
  std::uint32_t network = 0;
  std::uint32_t mask = 0;
};

/// "a.b.c.d" or "a.b.c.d/n" (n = 0..32). Host bits below the prefix are ignored.
bool ParseAllowRule(const std::string& text, AllowRule* rule) {
  const std::size_t slash = text.find('/');
  const std::string address = text.substr(0, slash);
  int prefix = 32;
  if (slash != std::string::npos) {
    const std::string bits = text.substr(slash + 1);
    if (bits.empty() || bits.size() > 2) return false;
    prefix = 0;
    for (const char c : bits) {
      if (c < '0' || c > '9') return false;
      prefix = prefix * 10 + (c - '0');
    }
    if (prefix > 32) return false;
  }
  in_addr parsed{};
  if (inet_pton(AF_INET, address.c_str(), &parsed) != 1) return false;
  rule->mask = prefix == 0 ? 0U : ~std::uint32_t{0} << (32 - prefix);
  rule->network = ntohl(parsed.s_addr) & rule->mask;
  return true;
}

std::int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string ErrnoText(int error) {
  return std::strerror(error);
}

}  // namespace

void EncodeInputRegisters(const CellStatus& status, std::uint16_t heartbeat, bool trigger_bit_high,
                          std::uint32_t triggers_requested, WordOrder order,
                          std::uint16_t out[reg::kInputCount]) {
  std::memset(out, 0, sizeof(std::uint16_t) * reg::kInputCount);
  std::uint16_t bits = 0;
  if (status.ready) bits |= reg::kStReady;
  if (trigger_bit_high && status.triggers_taken == triggers_requested) bits |= reg::kStTriggerAck;
  if (status.busy) bits |= reg::kStBusy;
  if (status.result_valid) bits |= reg::kStResultValid;
  if (status.pass) bits |= reg::kStPass;
  if (status.reject) bits |= reg::kStReject;
  if (status.error) bits |= reg::kStError;
  if (status.online) bits |= reg::kStOnline;
  if (status.trigger_enabled) bits |= reg::kStTriggerEnabled;
  out[reg::kStatus] = bits;
  out[reg::kHeartbeat] = heartbeat;
  PutU32(status.acquisition_id, order, out + reg::kAcquisitionId);
  PutU32(status.result_id, order, out + reg::kResultId);
  out[reg::kResultCode] = static_cast<std::uint16_t>(status.result_code);
  out[reg::kRejectReason] = status.reject_reason;
  out[reg::kErrorCode] = static_cast<std::uint16_t>(status.error_code);
  out[reg::kActiveJob] = status.job;
  const float pose[6] = {status.x_mm,   status.y_mm,   status.z_mm,
                         status.rx_deg, status.ry_deg, status.rz_deg};
  for (int i = 0; i < 6; ++i) {
    PutFloat(pose[i], order, out + reg::kPoseFloat + 2 * i);
    // [mm] -> [um] and [deg] -> [mdeg]: both a factor 1000.
    PutI32(ToFixed(pose[i], 1000.0), order, out + reg::kPoseInt + 2 * i);
  }
  PutFloat(status.score, order, out + reg::kScoreFloat);
  out[reg::kScoreU16] = ScoreU16(status.score);
  out[reg::kLinesMatched] = status.lines_matched;
  PutU32(status.processing_us, order, out + reg::kProcessingUs);
  out[reg::kViewClass] = status.view_class;
  out[reg::kObject] = status.object;
  PutU32(status.missed_triggers, order, out + reg::kMissedTriggers);
  PutU32(status.frames, order, out + reg::kFrames);
  out[reg::kPoseSigma] = UnsignedFixedU16(status.pose_sigma_px, 100.0);         // 1/100 px
  out[reg::kEdgeContrast] = UnsignedFixedU16(status.edge_contrast_grey, 10.0);  // 1/10 grey
}

bool ModbusServerOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  in_addr parsed{};
  if (inet_pton(AF_INET, listen_address.c_str(), &parsed) != 1)
    return fail("modbus.listen_address: \"" + listen_address + "\" is not an IPv4 address");
  if (port < 0 || port > 65535)
    return fail("modbus.port: " + std::to_string(port) + " is not a TCP port (0..65535)");
  if (max_clients < 1 || max_clients > 64)
    return fail("modbus.max_clients: " + std::to_string(max_clients) + " is out of range (1..64)");
  if (unit_id < 0 || unit_id > 255)
    return fail("modbus.unit_id: " + std::to_string(unit_id) + " is out of range (0..255)");
  if (idle_timeout_ms < 0)
    return fail("modbus.idle_timeout_ms: " + std::to_string(idle_timeout_ms) +
                " must be >= 0 (0 = never)");
  if (job_count < 1 || job_count > 16)
    return fail("modbus.job_count: " + std::to_string(job_count) + " is out of range (1..16)");
  for (std::size_t i = 0; i < allowed_clients.size(); ++i) {
    AllowRule rule;
    if (!ParseAllowRule(allowed_clients[i], &rule))
      return fail("modbus.allowed_clients[" + std::to_string(i) + "]: \"" + allowed_clients[i] +
                  "\" is not an IPv4 address or CIDR block (a.b.c.d or a.b.c.d/0..32)");
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// The request path (ModbusRequestHandler)

struct ModbusRequestHandler::Impl {
  /// A request that passed Check(). Only the fields of its function code are set.
  struct Request {
    int function = 0;
    int write_address = 0;
    int write_count = 0;
    const std::uint8_t* write_values = nullptr;  ///< big-endian u16 values inside the ADU
  };

  Impl(const ModbusServerOptions& o, CellState& s) : options(o), state(s) {}

  int Init(int port, std::string* reason) {
    Release();
    for (auto* counter : {&requests_, &exceptions_, &malformed_})
      counter->store(0);
    ctx = modbus_new_tcp(options.listen_address.c_str(), port);
    if (!ctx) {
      const int error = errno;
      *reason = "modbus: modbus_new_tcp for " + options.listen_address + ":" +
                std::to_string(port) + ": " + ErrnoText(error);
      return -error;
    }
    mapping =
        modbus_mapping_new_start_address(0, 0, 0, 0, 0, reg::kHoldingCount, 0, reg::kInputCount);
    if (!mapping) {
      const int error = errno;
      *reason = "modbus: modbus_mapping_new_start_address: " + ErrnoText(error);
      Release();
      return -error;
    }
    control = 0;
    job = state.control.job.load(std::memory_order_relaxed);
    mapping->tab_registers[reg::kControl] = control;
    mapping->tab_registers[reg::kJobSelect] = job;
    return 0;
  }

  void Release() {
    if (ctx) {
      modbus_set_socket(ctx, -1);  // the sockets are ours; libmodbus must not close them
      modbus_free(ctx);
      ctx = nullptr;
    }
    if (mapping) modbus_mapping_free(mapping);
    mapping = nullptr;
  }

  Outcome Consume(int fd, std::uint8_t* buffer, std::size_t* length) {
    std::size_t offset = 0;
    Outcome outcome = Outcome::kOk;
    while (*length - offset >= kMbapLength) {
      const std::uint8_t* adu = buffer + offset;
      const unsigned protocol = U16(adu + 2);
      const unsigned field = U16(adu + 4);
      if (protocol != 0 || field < kMinLengthField || field > kMaxLengthField) {
        malformed_.fetch_add(1, std::memory_order_relaxed);
        outcome = Outcome::kMalformed;
        break;
      }
      const std::size_t adu_length = 6 + field;
      if (*length - offset < adu_length) break;
      if (!Answer(fd, adu, adu_length)) {
        outcome = Outcome::kReplyFailed;
        break;
      }
      offset += adu_length;
    }
    if (offset > 0) {
      std::memmove(buffer, buffer + offset, *length - offset);
      *length -= offset;
    }
    return outcome;
  }

  /// The JOB SELECT values accepted: 0 .. JobCount() - 1, as the loop last published them (a
  /// reload changes them), or the option before it has published.
  int JobCount() const {
    const int published = state.status.Load().job_count;
    return published > 0 ? published : options.job_count;
  }

  /// 0 when libmodbus may answer `adu` normally, else the exception code to reply.
  int Check(const std::uint8_t* adu, std::size_t adu_length, Request* request) const {
    const int unit = adu[6];
    if (unit != options.unit_id && unit != 0 && unit != 255) return MODBUS_EXCEPTION_GATEWAY_TARGET;
    const std::uint8_t* pdu = adu + kMbapLength;
    const std::size_t pdu_length = adu_length - kMbapLength;  // >= 1: the function code
    request->function = pdu[0];
    int read_limit = 0;  // register count of the table a read addresses; 0 = no read
    int read_address = 0;
    int read_count = 0;
    switch (request->function) {
      case kFcReadHolding:
      case kFcReadInput:
        if (pdu_length != 5) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        read_address = U16(pdu + 1);
        read_count = U16(pdu + 3);
        read_limit = request->function == kFcReadHolding ? reg::kHoldingCount : reg::kInputCount;
        if (read_count < 1 || read_count > MODBUS_MAX_READ_REGISTERS)
          return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        break;
      case kFcWriteSingle:
        if (pdu_length != 5) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        request->write_address = U16(pdu + 1);
        request->write_count = 1;
        request->write_values = pdu + 3;
        break;
      case kFcWriteMultiple:
        if (pdu_length < 6) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        request->write_address = U16(pdu + 1);
        request->write_count = U16(pdu + 3);
        request->write_values = pdu + 6;
        if (request->write_count < 1 || request->write_count > MODBUS_MAX_WRITE_REGISTERS ||
            pdu[5] != 2 * request->write_count || pdu_length != 6U + pdu[5])
          return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        break;
      case kFcWriteAndRead:
        if (pdu_length < 10) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        read_address = U16(pdu + 1);
        read_count = U16(pdu + 3);
        read_limit = reg::kHoldingCount;
        request->write_address = U16(pdu + 5);
        request->write_count = U16(pdu + 7);
        request->write_values = pdu + 10;
        if (read_count < 1 || read_count > MODBUS_MAX_WR_READ_REGISTERS ||
            request->write_count < 1 || request->write_count > MODBUS_MAX_WR_WRITE_REGISTERS ||
            pdu[9] != 2 * request->write_count || pdu_length != 10U + pdu[9])
          return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        break;
      default:
        return MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
    }
    if (read_limit > 0 && read_address + read_count > read_limit)
      return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
    if (request->write_count > 0 &&
        request->write_address + request->write_count > reg::kHoldingWritableCount)
      return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
    for (int i = 0; i < request->write_count; ++i) {
      const std::uint16_t value = U16(request->write_values + 2 * i);
      const int address = request->write_address + i;
      if (address == reg::kControl && (value & ~reg::kCtlAllBits) != 0)
        return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
      if (address == reg::kJobSelect && value >= JobCount())
        return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    }
    return 0;
  }

  /// Applies a checked write to the inbox. The trigger edge counter is stored last and the loop
  /// loads it first, so a write that sets the job, the enable level, an ack or a clear together
  /// with the trigger takes effect as a whole: the trigger sees the rest of it.
  void ApplyWrite(const Request& request) {
    std::uint16_t new_control = control;
    bool control_written = false;
    for (int i = 0; i < request.write_count; ++i) {
      const std::uint16_t value = U16(request.write_values + 2 * i);
      if (request.write_address + i == reg::kControl) {
        new_control = value;
        control_written = true;
      } else {
        job = value;
        state.control.job.store(job, std::memory_order_release);
      }
    }
    mapping->tab_registers[reg::kJobSelect] = job;
    if (!control_written) return;
    state.control.trigger_enable.store((new_control & reg::kCtlTriggerEnable) != 0,
                                       std::memory_order_release);
    const auto rising = static_cast<std::uint16_t>(new_control & ~control);
    if (rising & reg::kCtlResultAck) state.control.acks.fetch_add(1, std::memory_order_acq_rel);
    if (rising & reg::kCtlClearError)
      state.control.clear_errors.fetch_add(1, std::memory_order_acq_rel);
    if (rising & reg::kCtlTrigger)
      state.control.modbus_triggers.fetch_add(1, std::memory_order_acq_rel);
    control = new_control;
    mapping->tab_registers[reg::kControl] = control;
  }

  /// Input registers and the holding mirror from the latest CellStatus.
  void RefreshImage() {
    const CellStatus status = state.status.Load();
    const auto heartbeat =
        static_cast<std::uint16_t>(state.heartbeat.load(std::memory_order_relaxed) & 0xFFFFU);
    EncodeInputRegisters(status, heartbeat, (control & reg::kCtlTrigger) != 0,
                         state.control.modbus_triggers.load(std::memory_order_acquire),
                         options.word_order, mapping->tab_input_registers);
    std::memcpy(mapping->tab_registers + reg::kHoldingMirrorBase, mapping->tab_input_registers,
                sizeof(std::uint16_t) * reg::kInputCount);
    // The job select register reads what the loop will use: a reload to fewer models resets
    // the inbox's job.
    job = state.control.job.load(std::memory_order_acquire);
    mapping->tab_registers[reg::kJobSelect] = job;
  }

  /// The exception reply to a request whose function code has its high bit set already
  /// (0x80-0xFF, the codes of exception replies): libmodbus would add 0x80 to it in one byte
  /// (0x83 -> 0x03, a broken FC 03 reply). Here the code keeps its high bit, as the exception
  /// reply to any function does: MBAP with the request's transaction and unit id, then the
  /// function code and the exception code.
  static bool ReplyHighFunctionException(int fd, const std::uint8_t* adu, int exception) {
    const std::uint8_t reply[kMbapLength + 2] = {
        adu[0], adu[1], 0, 0, 0, 3, adu[6], adu[kMbapLength], static_cast<std::uint8_t>(exception)};
    return send(fd, reply, sizeof reply, MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof reply);
  }

  /// Replies to one complete ADU. False when the reply could not be sent (drop the client).
  bool Answer(int fd, const std::uint8_t* adu, std::size_t adu_length) {
    Request request;
    const int exception = Check(adu, adu_length, &request);
    modbus_set_socket(ctx, fd);
    // Counted before the send, so a client that has its reply sees it in stats().
    requests_.fetch_add(1, std::memory_order_relaxed);
    if (exception != 0) {
      exceptions_.fetch_add(1, std::memory_order_relaxed);
      if (request.function >= 0x80) return ReplyHighFunctionException(fd, adu, exception);
      return modbus_reply_exception(ctx, adu, static_cast<unsigned>(exception)) > 0;
    }
    if (request.write_count > 0) ApplyWrite(request);  // 23: the write happens before the read
    if (request.function != kFcWriteSingle && request.function != kFcWriteMultiple) RefreshImage();
    return modbus_reply(ctx, adu, static_cast<int>(adu_length), mapping) > 0;
  }

  const ModbusServerOptions options;
  CellState& state;
  modbus_t* ctx = nullptr;
  modbus_mapping_t* mapping = nullptr;
  std::uint16_t control = 0;  ///< last value written to holding kControl
  std::uint16_t job = 0;      ///< last value written to holding kJobSelect
  std::atomic<std::uint64_t> requests_{0}, exceptions_{0}, malformed_{0};
};

ModbusRequestHandler::ModbusRequestHandler(const ModbusServerOptions& options, CellState& state)
    : impl_(std::make_unique<Impl>(options, state)) {}

ModbusRequestHandler::~ModbusRequestHandler() {
  impl_->Release();
}

int ModbusRequestHandler::Init(int port, std::string* reason) {
  return impl_->Init(port, reason);
}

void ModbusRequestHandler::Release() {
  impl_->Release();
}

ModbusRequestHandler::Outcome ModbusRequestHandler::Consume(int fd, std::uint8_t* buffer,
                                                            std::size_t* length) {
  return impl_->Consume(fd, buffer, length);
}

std::uint64_t ModbusRequestHandler::requests() const {
  return impl_->requests_.load(std::memory_order_relaxed);
}

std::uint64_t ModbusRequestHandler::exceptions() const {
  return impl_->exceptions_.load(std::memory_order_relaxed);
}

std::uint64_t ModbusRequestHandler::malformed() const {
  return impl_->malformed_.load(std::memory_order_relaxed);
}

// ---------------------------------------------------------------------------------------------
// The server: sockets, poll loop, thread

struct ModbusServer::Impl {
  /// One connection. `buffer` holds at most one incomplete ADU between two reads.
  struct Client {
    int fd = -1;
    std::size_t length = 0;       ///< [bytes] buffered
    std::int64_t last_rx_ms = 0;  ///< [ms, steady clock] accept or last received byte
    std::uint8_t buffer[ModbusRequestHandler::kMaxAduBytes] = {};
  };

  Impl(const ModbusServerOptions& o, CellState& s) : options(o), state(s), handler(options, s) {}

  int Fail(int error, std::string message) {
    reason = std::move(message);
    Teardown();
    return -error;
  }
  /// Fail() with errno: "<what><detail>: <strerror>". Reads errno before anything else runs.
  int FailErrno(const char* what, const std::string& detail) {
    const int error = errno;
    return Fail(error, what + detail + ": " + ErrnoText(error));
  }

  int Start() {
    if (thread.joinable()) {
      reason = "modbus: already started";
      return -EBUSY;
    }
    std::string error;
    if (!options.IsValid(&error)) {
      reason = error;
      return -EINVAL;
    }
    reason.clear();
    allow.clear();
    allow.reserve(options.allowed_clients.size());
    for (const std::string& entry : options.allowed_clients) {
      AllowRule rule;
      ParseAllowRule(entry, &rule);  // validated by IsValid()
      allow.push_back(rule);
    }
    for (auto* counter : {&connections, &refused, &dropped})
      counter->store(0);
    clients_now.store(0);

    const std::string where = options.listen_address + ":" + std::to_string(options.port);
    wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (wake_fd < 0) return FailErrno("modbus: eventfd", "");
    listen_fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (listen_fd < 0) return FailErrno("modbus: socket", "");
    const int one = 1;
    if (setsockopt(listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0)
      return FailErrno("modbus: SO_REUSEADDR on ", where);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(options.port));
    inet_pton(AF_INET, options.listen_address.c_str(), &address.sin_addr);
    if (bind(listen_fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0)
      return FailErrno("modbus: cannot bind ", where);
    if (listen(listen_fd, SOMAXCONN) != 0) return FailErrno("modbus: cannot listen on ", where);
    socklen_t address_length = sizeof address;
    if (getsockname(listen_fd, reinterpret_cast<sockaddr*>(&address), &address_length) != 0)
      return FailErrno("modbus: getsockname on ", where);
    bound_port = ntohs(address.sin_port);

    if (const int rc = handler.Init(bound_port, &error); rc != 0) return Fail(-rc, error);

    clients.assign(static_cast<std::size_t>(options.max_clients), Client{});
    pollfds.assign(clients.size() + 2, pollfd{});
    pollfds[0] = {wake_fd, POLLIN, 0};
    accept_paused_until_ms = 0;
    stop.store(false);
    try {
      thread = std::thread([this] { Run(); });
    } catch (const std::system_error& e) {
      return Fail(e.code().value(), std::string("modbus: cannot start the thread: ") + e.what());
    }
    pthread_setname_np(thread.native_handle(), "modbus");
    return 0;
  }

  void Stop() {
    if (thread.joinable()) {
      stop.store(true);
      const std::uint64_t one = 1;
      // A full eventfd counter (EAGAIN) still wakes poll(); the thread also checks every 50 ms.
      [[maybe_unused]] const ssize_t written = write(wake_fd, &one, sizeof one);
      thread.join();
    }
    Teardown();
  }

  /// Closes every socket and frees the libmodbus objects. Only with the thread stopped.
  void Teardown() {
    for (std::size_t i = 0; i < clients.size(); ++i)
      if (clients[i].fd >= 0) CloseClient(i, false);
    if (listen_fd >= 0) close(listen_fd);
    if (wake_fd >= 0) close(wake_fd);
    listen_fd = wake_fd = -1;
    handler.Release();
  }

  void Run() {
    while (!stop.load(std::memory_order_acquire)) {
      const std::int64_t before = NowMs();
      pollfds[1] = {before < accept_paused_until_ms ? -1 : listen_fd, POLLIN, 0};
      for (std::size_t i = 0; i < clients.size(); ++i)
        pollfds[i + 2] = {clients[i].fd, POLLIN, 0};
      const int ready = poll(pollfds.data(), pollfds.size(), kPollTimeoutMs);
      if (ready < 0 && errno != EINTR) {
        // Only ENOMEM is possible here: retry after one poll period instead of spinning.
        std::this_thread::sleep_for(std::chrono::milliseconds(kPollTimeoutMs));
        continue;
      }
      const std::int64_t now = NowMs();
      if (ready > 0) {
        if (pollfds[0].revents & POLLIN) {
          std::uint64_t count = 0;
          [[maybe_unused]] const ssize_t n = read(wake_fd, &count, sizeof count);
        }
        // Clients first: a slot freed here is only reused by an accept below, whose socket
        // has not been polled yet.
        for (std::size_t i = 0; i < clients.size(); ++i)
          if (clients[i].fd >= 0 && pollfds[i + 2].revents != 0) Service(i, now);
        if (pollfds[1].revents & POLLIN) AcceptAll(now);
      }
      if (options.idle_timeout_ms > 0) {
        for (std::size_t i = 0; i < clients.size(); ++i)
          if (clients[i].fd >= 0 && now - clients[i].last_rx_ms >= options.idle_timeout_ms)
            CloseClient(i, true);
      }
    }
  }

  [[nodiscard]] bool Allowed(std::uint32_t peer) const {
    if (allow.empty()) return true;
    for (const AllowRule& rule : allow)
      if ((peer & rule.mask) == rule.network) return true;
    return false;
  }

  void AcceptAll(std::int64_t now) {
    for (;;) {
      sockaddr_in peer{};
      socklen_t peer_length = sizeof peer;
      const int fd = accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &peer_length,
                             SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EINTR || errno == ECONNABORTED) continue;
        // EMFILE, ENFILE, ENOBUFS, ENOMEM leave the connection pending and the listener
        // readable: pause it briefly instead of spinning.
        if (errno != EAGAIN && errno != EWOULDBLOCK) accept_paused_until_ms = now + kAcceptPauseMs;
        return;
      }
      std::size_t slot = clients.size();
      for (std::size_t i = 0; i < clients.size() && slot == clients.size(); ++i)
        if (clients[i].fd < 0) slot = i;
      if (!Allowed(ntohl(peer.sin_addr.s_addr)) || slot == clients.size()) {
        refused.fetch_add(1, std::memory_order_relaxed);  // before the peer can see the close
        close(fd);
        continue;
      }
      const int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      Client& client = clients[slot];
      client.fd = fd;
      client.length = 0;
      client.last_rx_ms = now;
      connections.fetch_add(1, std::memory_order_relaxed);
      clients_now.fetch_add(1, std::memory_order_relaxed);
    }
  }

  /// `by_us`: counted as dropped (malformed, reply not sendable, idle), not a peer close.
  /// The counters change before the close, so a peer that sees the close sees them too.
  void CloseClient(std::size_t slot, bool by_us) {
    if (by_us) dropped.fetch_add(1, std::memory_order_relaxed);
    clients_now.fetch_sub(1, std::memory_order_relaxed);
    close(clients[slot].fd);
    clients[slot].fd = -1;
    clients[slot].length = 0;
  }

  /// One recv() and every complete ADU in the buffer answered, in order.
  void Service(std::size_t slot, std::int64_t now) {
    Client& client = clients[slot];
    const ssize_t n =
        recv(client.fd, client.buffer + client.length, sizeof client.buffer - client.length, 0);
    if (n == 0) return CloseClient(slot, false);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return;
      return CloseClient(slot, false);
    }
    client.length += static_cast<std::size_t>(n);
    client.last_rx_ms = now;
    // The rest is less than one ADU (< 260 bytes), so the buffer always has room for more.
    if (handler.Consume(client.fd, client.buffer, &client.length) !=
        ModbusRequestHandler::Outcome::kOk)
      CloseClient(slot, true);
  }

  ModbusServerOptions options;
  CellState& state;
  std::string reason;
  std::vector<AllowRule> allow;

  // Owned by the server thread while it runs.
  std::vector<Client> clients;
  std::vector<pollfd> pollfds;  ///< [0] wake eventfd, [1] listener, [2 + i] clients[i]
  std::int64_t accept_paused_until_ms = 0;
  ModbusRequestHandler handler;  ///< the request path: libmodbus context, register image

  int listen_fd = -1;
  int wake_fd = -1;
  int bound_port = 0;
  std::thread thread;
  std::atomic<bool> stop{false};

  std::atomic<std::uint64_t> connections{0}, refused{0}, dropped{0};
  std::atomic<int> clients_now{0};
};

ModbusServer::ModbusServer(const ModbusServerOptions& options, CellState& state)
    : impl_(std::make_unique<Impl>(options, state)) {}

ModbusServer::~ModbusServer() {
  Stop();
}

int ModbusServer::Start() {
  return impl_->Start();
}

void ModbusServer::Stop() {
  impl_->Stop();
}

const char* ModbusServer::reason() const {
  return impl_->reason.c_str();
}

int ModbusServer::port() const {
  return impl_->bound_port;
}

ModbusStats ModbusServer::stats() const {
  ModbusStats s;
  s.requests = impl_->handler.requests();
  s.exceptions = impl_->handler.exceptions();
  s.malformed = impl_->handler.malformed();
  s.connections = impl_->connections.load(std::memory_order_relaxed);
  s.refused = impl_->refused.load(std::memory_order_relaxed);
  s.dropped = impl_->dropped.load(std::memory_order_relaxed);
  s.clients = impl_->clients_now.load(std::memory_order_relaxed);
  return s;
}

}  // namespace tribors::io
