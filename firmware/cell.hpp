#pragma once
/// The cell: one recognition loop wired to a camera, the PLC (Modbus TCP) and GPIO.
///
///     Start():  calibration + models (one Recognizer per job) -> camera open/configure/start ->
///               frame slot -> Modbus server -> GPIO. Everything the loop needs is allocated here.
///     Step():   one iteration of the loop (the service calls it until told to stop):
///               PLC inputs (ack, clear error, job select) -> wait for a trigger (free run:
///               none; Modbus or GPIO edge; camera hardware trigger: the frame itself) ->
///               grab -> recognize -> pose in the cell frame -> publish (register image via
///               SeqLock, GPIO PASS/REJECT pulse, one log line) -> watchdog.
///               Camera faults publish a FAULT result, raise the error code and FAULT output,
///               and the camera is reopened with backoff until it delivers again.
///     Reload(): between cycles, replaces models, calibration, recognition settings, extrinsics
///               and diagnostics from a new config; on any error the old ones stay.
///
/// Handshake (Modbus trigger): trigger edge -> trigger ack (Modbus server) -> busy -> result
/// valid with a new result id -> PLC ack -> result valid clears, ready again. While a result is
/// unacknowledged the cell is not ready and triggers are counted as missed (error
/// trigger_overrun) unless the config allows overwriting. Every accepted trigger ends in exactly
/// one result: match, reject, or fault.
///
/// Step() allocates nothing after the first cycles (proved by tests/firmware/cell_alloc_test),
/// except for the optional diagnostics that say so in the config (overlay images).

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "drivers/camera/frame_source.hpp"
#include "drivers/io/cell_state.hpp"
#include "drivers/io/modbus_server.hpp"
#include "firmware/cell_config.hpp"

namespace tribors::cell {

/// Process exit codes of tribors-cell (also in systemd/README.md).
inline constexpr int kExitOk = 0;       ///< clean stop (SIGTERM/SIGINT)
inline constexpr int kExitFailure = 1;  ///< runtime failure (port in use, GPIO chip missing...)
inline constexpr int kExitConfig = 2;   ///< bad command line or config file
inline constexpr int kExitData = 3;     ///< bad model or calibration file

/// Test seams. Empty members mean the real thing.
struct CellHooks {
  /// Creates the frame source for a URI (default: camera::CreateFrameSource).
  std::function<std::unique_ptr<camera::FrameSource>(const std::string& uri, std::string* error)>
      make_source;
  /// Called by the loop thread at least every 100 ms while a Step() waits for the camera (grab
  /// slices, camera down), so that the service can feed the systemd watchdog through a long grab
  /// timeout. Must not block or allocate.
  std::function<void()> alive;
};

/// Counters for tests, the STATUS line and the benchmark. Loop thread only.
struct CellCounters {
  std::uint64_t steps = 0;
  std::uint64_t cycles = 0;  ///< frames recognized
  std::uint64_t matches = 0;
  std::uint64_t rejects = 0;
  std::uint64_t faults = 0;  ///< fault results published
  std::uint64_t reconnects = 0;
  std::uint64_t reloads = 0;  ///< successful reloads
  std::uint64_t last_frame_id = 0;
  std::int64_t last_trigger_to_result_ns = 0;  ///< trigger seen -> result published
};

class Cell {
 public:
  explicit Cell(CellConfig config, CellHooks hooks = {});
  ~Cell();
  Cell(const Cell&) = delete;
  Cell& operator=(const Cell&) = delete;

  /// Builds everything. Returns kExitOk, or an exit code with a one-line message in `error`.
  /// A camera that cannot be opened is not a start failure: the cell starts in FAULT and keeps
  /// reconnecting (a cell must come up and tell the PLC). A malformed camera URI is.
  int Start(std::string* error);
  /// Validates calibration, models and the camera URI without opening anything else
  /// (`tribors-cell --check`). Same codes as Start().
  int Check(std::string* error);
  /// One loop iteration; returns within ~100 ms (so stop and reload requests are seen quickly).
  void Step();
  /// Replaces models, calibration and recognition settings from `config` between cycles.
  /// False (and the old ones stay, error code reload_failed) with a message in `error`.
  bool Reload(const CellConfig& config, std::string* error);
  /// A reload that failed before Reload() could be called (the new config does not parse):
  /// logged, and the PLC sees error reload_failed; the running config stays.
  void ReloadFailed(const std::string& why);
  /// Async-signal-safe: makes a Step() waiting on the camera return at once.
  void RequestStop();
  /// Stops the servers and the camera. Idempotent. False when a camera call of the reconnect
  /// (closing or reopening a camera that went away, which Aravis can make last seconds) did not
  /// end within 500 ms: everything else is stopped and that call is left running; the destructor
  /// waits for it, and tribors-cell exits without waiting (main.cpp).
  bool Shutdown();

  [[nodiscard]] const io::CellState& state() const;
  [[nodiscard]] io::CellStatus status() const;
  [[nodiscard]] const CellCounters& counters() const;
  [[nodiscard]] int modbus_port() const;  ///< bound port (config port 0 = ephemeral)
  /// The Modbus server's counters (requests answered, exceptions, drops); zero when it is off.
  [[nodiscard]] io::ModbusStats modbus_stats() const;
  [[nodiscard]] const CellConfig& config() const;
  /// One line for systemd's STATUS=: frame rate, last result, faults.
  void FormatStatus(char* out, std::size_t size) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// x_cell = R x_cam + t from the config.
struct CellPose {
  double x_mm, y_mm, z_mm, rx_deg, ry_deg, rz_deg;
};
/// The model's pose in the cell frame, as published: translation in mm, rotation as
/// R = Rz(rz) * Ry(ry) * Rx(rx) in degrees (rx, rz in (-180, 180], ry in [-90, 90]).
CellPose ToCellPose(const std::array<double, 9>& cell_R, const std::array<double, 3>& cell_t,
                    const double camera_R[9], const double camera_t[3]);

}  // namespace tribors::cell
