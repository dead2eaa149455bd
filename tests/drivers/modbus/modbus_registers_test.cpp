// EncodeInputRegisters (the register image), ModbusServerOptions::IsValid and the ToString names.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string>

#include "drivers/io/modbus_server.hpp"

namespace tribors::io {
namespace {

using Image = std::uint16_t[reg::kInputCount];

std::uint32_t Join(const Image& image, int address, WordOrder order) {
  const std::uint32_t first = image[address];
  const std::uint32_t second = image[address + 1];
  return order == WordOrder::kHighFirst ? (first << 16) | second : (second << 16) | first;
}

CellStatus SampleStatus() {
  CellStatus s;
  s.ready = true;
  s.result_valid = true;
  s.pass = true;
  s.online = true;
  s.triggers_taken = 3;
  s.acquisition_id = 0x12345678U;
  s.result_id = 0x00010002U;
  s.result_code = ResultCode::kMatch;
  s.reject_reason = 0;
  s.error_code = ErrorCode::kNone;
  s.job = 2;
  s.x_mm = 123.5F;   // 0x42F70000
  s.y_mm = -1.25F;   // 0xBFA00000
  s.z_mm = 100.25F;  // 100250 um = 0x0001879A
  s.rx_deg = 0.0F;
  s.ry_deg = 45.0F;
  s.rz_deg = -90.5F;  // -90500 mdeg = 0xFFFE9E7C
  s.score = 0.87654F;
  s.pose_sigma_px = 1.234F;
  s.edge_contrast_grey = 12.34F;
  s.lines_matched = 37;
  s.view_class = 11;
  s.object = 1;
  s.processing_us = 0x0002A000U;
  s.missed_triggers = 70000;
  s.frames = 0xFFFFFFFFU;
  return s;
}

TEST(EncodeInputRegisters, FloatsInBothWordOrders) {
  Image high{}, low{};
  const CellStatus s = SampleStatus();
  EncodeInputRegisters(s, 0, false, 0, WordOrder::kHighFirst, high);
  EncodeInputRegisters(s, 0, false, 0, WordOrder::kLowFirst, low);
  EXPECT_EQ(high[reg::kPoseFloat + 0], 0x42F7);
  EXPECT_EQ(high[reg::kPoseFloat + 1], 0x0000);
  EXPECT_EQ(low[reg::kPoseFloat + 0], 0x0000);
  EXPECT_EQ(low[reg::kPoseFloat + 1], 0x42F7);
  EXPECT_EQ(high[reg::kPoseFloat + 2], 0xBFA0);
  EXPECT_EQ(low[reg::kPoseFloat + 3], 0xBFA0);
  const float pose[6] = {s.x_mm, s.y_mm, s.z_mm, s.rx_deg, s.ry_deg, s.rz_deg};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(std::bit_cast<float>(Join(high, reg::kPoseFloat + 2 * i, WordOrder::kHighFirst)),
              pose[i]);
    EXPECT_EQ(std::bit_cast<float>(Join(low, reg::kPoseFloat + 2 * i, WordOrder::kLowFirst)),
              pose[i]);
  }
  EXPECT_EQ(std::bit_cast<float>(Join(high, reg::kScoreFloat, WordOrder::kHighFirst)), s.score);
  EXPECT_EQ(std::bit_cast<float>(Join(low, reg::kScoreFloat, WordOrder::kLowFirst)), s.score);
}

TEST(EncodeInputRegisters, Int32PoseInMicrometresAndMillidegrees) {
  Image high{}, low{};
  const CellStatus s = SampleStatus();
  EncodeInputRegisters(s, 0, false, 0, WordOrder::kHighFirst, high);
  EncodeInputRegisters(s, 0, false, 0, WordOrder::kLowFirst, low);
  // z = 100.25 mm = 100250 um = 0x0001879A.
  EXPECT_EQ(high[reg::kPoseInt + 4], 0x0001);
  EXPECT_EQ(high[reg::kPoseInt + 5], 0x879A);
  EXPECT_EQ(low[reg::kPoseInt + 4], 0x879A);
  EXPECT_EQ(low[reg::kPoseInt + 5], 0x0001);
  // rz = -90.5 deg = -90500 mdeg, two's complement 0xFFFE9E7C.
  EXPECT_EQ(high[reg::kPoseInt + 10], 0xFFFE);
  EXPECT_EQ(high[reg::kPoseInt + 11], 0x9E7C);
  EXPECT_EQ(low[reg::kPoseInt + 10], 0x9E7C);
  EXPECT_EQ(low[reg::kPoseInt + 11], 0xFFFE);
  const std::int32_t expected[6] = {123500, -1250, 100250, 0, 45000, -90500};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(static_cast<std::int32_t>(Join(high, reg::kPoseInt + 2 * i, WordOrder::kHighFirst)),
              expected[i]);
    EXPECT_EQ(static_cast<std::int32_t>(Join(low, reg::kPoseInt + 2 * i, WordOrder::kLowFirst)),
              expected[i]);
  }
}

TEST(EncodeInputRegisters, Int32PoseRoundsSaturatesAndMapsNanToZero) {
  CellStatus s;
  s.x_mm = 0.0004F;   // 0.4 um -> 0
  s.y_mm = -0.0006F;  // -0.6 um -> -1
  s.z_mm = 1e10F;     // beyond int32 um -> INT32_MAX
  s.rx_deg = -1e10F;  // -> INT32_MIN
  s.ry_deg = std::numeric_limits<float>::quiet_NaN();
  s.rz_deg = std::numeric_limits<float>::infinity();
  Image image{};
  EncodeInputRegisters(s, 0, false, 0, WordOrder::kHighFirst, image);
  const std::int32_t expected[6] = {0,
                                    -1,
                                    std::numeric_limits<std::int32_t>::max(),
                                    std::numeric_limits<std::int32_t>::min(),
                                    0,
                                    std::numeric_limits<std::int32_t>::max()};
  for (int i = 0; i < 6; ++i)
    EXPECT_EQ(static_cast<std::int32_t>(Join(image, reg::kPoseInt + 2 * i, WordOrder::kHighFirst)),
              expected[i])
        << "axis " << i;
  // The float registers carry the NaN as is.
  EXPECT_TRUE(
      std::isnan(std::bit_cast<float>(Join(image, reg::kPoseFloat + 8, WordOrder::kHighFirst))));
}

TEST(EncodeInputRegisters, IdsCountersAndPlainFields) {
  Image high{}, low{};
  const CellStatus s = SampleStatus();
  EncodeInputRegisters(s, 0xBEEF, false, 0, WordOrder::kHighFirst, high);
  EncodeInputRegisters(s, 0xBEEF, false, 0, WordOrder::kLowFirst, low);
  EXPECT_EQ(high[reg::kHeartbeat], 0xBEEF);
  EXPECT_EQ(high[reg::kAcquisitionId], 0x1234);
  EXPECT_EQ(high[reg::kAcquisitionId + 1], 0x5678);
  EXPECT_EQ(low[reg::kAcquisitionId], 0x5678);
  EXPECT_EQ(low[reg::kAcquisitionId + 1], 0x1234);
  for (const WordOrder order : {WordOrder::kHighFirst, WordOrder::kLowFirst}) {
    const Image& image = order == WordOrder::kHighFirst ? high : low;
    EXPECT_EQ(Join(image, reg::kResultId, order), 0x00010002U);
    EXPECT_EQ(Join(image, reg::kProcessingUs, order), 0x0002A000U);
    EXPECT_EQ(Join(image, reg::kMissedTriggers, order), 70000U);
    EXPECT_EQ(Join(image, reg::kFrames, order), 0xFFFFFFFFU);
  }
  EXPECT_EQ(high[reg::kResultCode], 1);
  EXPECT_EQ(high[reg::kRejectReason], 0);
  EXPECT_EQ(high[reg::kErrorCode], 0);
  EXPECT_EQ(high[reg::kActiveJob], 2);
  EXPECT_EQ(high[reg::kScoreU16], 8765);
  EXPECT_EQ(high[reg::kLinesMatched], 37);
  EXPECT_EQ(high[reg::kPoseSigma], 123);     // 1/100 px
  EXPECT_EQ(low[reg::kPoseSigma], 123);      // one register: no word order
  EXPECT_EQ(high[reg::kEdgeContrast], 123);  // 1/10 grey level
  EXPECT_EQ(low[reg::kEdgeContrast], 123);
  EXPECT_EQ(high[reg::kViewClass], 11);
  EXPECT_EQ(high[reg::kObject], 1);

  CellStatus fault;
  fault.result_code = ResultCode::kFault;
  fault.error_code = ErrorCode::kCameraLost;
  fault.reject_reason = 7;
  EncodeInputRegisters(fault, 0, false, 0, WordOrder::kHighFirst, high);
  EXPECT_EQ(high[reg::kResultCode], 3);
  EXPECT_EQ(high[reg::kErrorCode], 2);
  EXPECT_EQ(high[reg::kRejectReason], 7);
}

/// Each of `values` in `field` encodes to the matching `expected` in the one register `address`
/// (a one-register value: the word order does not matter).
void ExpectOneRegister(float CellStatus::*field, int address, std::span<const float> values,
                       std::span<const std::uint16_t> expected) {
  ASSERT_EQ(values.size(), expected.size());
  for (std::size_t i = 0; i < values.size(); ++i) {
    for (WordOrder order : {WordOrder::kHighFirst, WordOrder::kLowFirst}) {
      CellStatus s;
      s.*field = values[i];
      Image image{};
      EncodeInputRegisters(s, 0, false, 0, order, image);
      EXPECT_EQ(image[address], expected[i]) << "register " << address << ", value " << values[i];
    }
  }
}

TEST(EncodeInputRegisters, ScoreU16IsClampedToTenThousandths) {
  const float scores[] = {0.0F,     1.0F, 0.5F,  0.99996F,
                          0.00004F, 1.5F, -0.1F, std::numeric_limits<float>::quiet_NaN()};
  const std::uint16_t expected[] = {0, 10000, 5000, 10000, 0, 10000, 0, 0};
  ExpectOneRegister(&CellStatus::score, reg::kScoreU16, scores, expected);
}

TEST(EncodeInputRegisters, PoseSigmaInHundredthsOfAPixelSaturates) {
  const float sigmas[] = {0.0F,    0.554F,
                          1.0F,    655.35F,
                          1000.0F, std::numeric_limits<float>::infinity(),
                          -1.0F,   std::numeric_limits<float>::quiet_NaN()};
  const std::uint16_t expected[] = {0, 55, 100, 65535, 65535, 65535, 0, 0};
  ExpectOneRegister(&CellStatus::pose_sigma_px, reg::kPoseSigma, sigmas, expected);
}

TEST(EncodeInputRegisters, EdgeContrastInTenthsOfAGreyLevelSaturates) {
  const float contrasts[] = {0.0F,    0.04F, 9.96F, 255.0F,
                             6553.5F, 1e9F,  -3.0F, std::numeric_limits<float>::quiet_NaN()};
  const std::uint16_t expected[] = {0, 0, 100, 2550, 65535, 65535, 0, 0};
  ExpectOneRegister(&CellStatus::edge_contrast_grey, reg::kEdgeContrast, contrasts, expected);
}

TEST(EncodeInputRegisters, EachStatusBit) {
  struct Case {
    bool CellStatus::*field;
    std::uint16_t bit;
  };
  const Case cases[] = {{&CellStatus::ready, reg::kStReady},
                        {&CellStatus::busy, reg::kStBusy},
                        {&CellStatus::result_valid, reg::kStResultValid},
                        {&CellStatus::pass, reg::kStPass},
                        {&CellStatus::reject, reg::kStReject},
                        {&CellStatus::error, reg::kStError},
                        {&CellStatus::online, reg::kStOnline},
                        {&CellStatus::trigger_enabled, reg::kStTriggerEnabled}};
  for (const Case& c : cases) {
    CellStatus s;
    s.*(c.field) = true;
    Image image{};
    EncodeInputRegisters(s, 0, false, 0, WordOrder::kHighFirst, image);
    EXPECT_EQ(image[reg::kStatus], c.bit);
  }
  CellStatus s = SampleStatus();
  Image image{};
  EncodeInputRegisters(s, 0, false, 0, WordOrder::kHighFirst, image);
  EXPECT_EQ(image[reg::kStatus],
            reg::kStReady | reg::kStResultValid | reg::kStPass | reg::kStOnline);
}

TEST(EncodeInputRegisters, TriggerAckNeedsTheBitHighAndTheTriggerTaken) {
  CellStatus s;
  s.triggers_taken = 5;
  Image image{};
  EncodeInputRegisters(s, 0, true, 5, WordOrder::kHighFirst, image);
  EXPECT_EQ(image[reg::kStatus], reg::kStTriggerAck);
  EncodeInputRegisters(s, 0, true, 6, WordOrder::kHighFirst, image);  // not taken yet
  EXPECT_EQ(image[reg::kStatus], 0);
  EncodeInputRegisters(s, 0, false, 5, WordOrder::kHighFirst, image);  // PLC cleared the bit
  EXPECT_EQ(image[reg::kStatus], 0);
}

TEST(EncodeInputRegisters, ReservedRegistersAreZero) {
  Image image;
  for (std::uint16_t& r : image)
    r = 0xFFFF;
  EncodeInputRegisters(SampleStatus(), 1, false, 0, WordOrder::kLowFirst, image);
  for (int a = reg::kResultRegisters; a < reg::kInputCount; ++a)
    EXPECT_EQ(image[a], 0) << a;
}

TEST(ModbusServerOptions, DefaultsAreValid) {
  ModbusServerOptions options;
  std::string error;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.allowed_clients = {"192.168.0.10", "10.0.0.0/24", "0.0.0.0/0", "10.1.2.3/8"};
  EXPECT_TRUE(options.IsValid(&error)) << error;
  EXPECT_TRUE(options.IsValid(nullptr));
}

TEST(ModbusServerOptions, MessagesNameTheFieldAndValue) {
  struct Case {
    void (*edit)(ModbusServerOptions&);
    const char* message;
  };
  const Case cases[] = {
      {[](ModbusServerOptions& o) { o.port = 70000; },
       "modbus.port: 70000 is not a TCP port (0..65535)"},
      {[](ModbusServerOptions& o) { o.port = -1; }, "modbus.port: -1 is not a TCP port (0..65535)"},
      {[](ModbusServerOptions& o) { o.max_clients = 0; },
       "modbus.max_clients: 0 is out of range (1..64)"},
      {[](ModbusServerOptions& o) { o.max_clients = 65; },
       "modbus.max_clients: 65 is out of range (1..64)"},
      {[](ModbusServerOptions& o) { o.unit_id = 256; },
       "modbus.unit_id: 256 is out of range (0..255)"},
      {[](ModbusServerOptions& o) { o.idle_timeout_ms = -5; },
       "modbus.idle_timeout_ms: -5 must be >= 0 (0 = never)"},
      {[](ModbusServerOptions& o) { o.job_count = 0; },
       "modbus.job_count: 0 is out of range (1..16)"},
      {[](ModbusServerOptions& o) { o.job_count = 17; },
       "modbus.job_count: 17 is out of range (1..16)"},
      {[](ModbusServerOptions& o) { o.listen_address = "localhost"; },
       "modbus.listen_address: \"localhost\" is not an IPv4 address"},
      {[](ModbusServerOptions& o) {
         o.allowed_clients = {"10.0.0.1", "10.0.0.0/33"};
       },
       "modbus.allowed_clients[1]: \"10.0.0.0/33\" is not an IPv4 address or CIDR block "
       "(a.b.c.d or a.b.c.d/0..32)"},
  };
  for (const Case& c : cases) {
    ModbusServerOptions options;
    c.edit(options);
    std::string error;
    EXPECT_FALSE(options.IsValid(&error)) << c.message;
    EXPECT_EQ(error, c.message);
  }
  for (const char* bad : {"", "10.0.0", "10.0.0.1/", "10.0.0.1/x", "10.0.0.1/-1", "10.0.0.1/024",
                          "300.0.0.1", "10.0.0.1 ", "::1"}) {
    ModbusServerOptions options;
    options.allowed_clients = {bad};
    EXPECT_FALSE(options.IsValid(nullptr)) << '"' << bad << '"';
  }
}

TEST(ModbusServer, StartRejectsInvalidOptionsWithTheMessage) {
  CellState state;
  ModbusServerOptions options;
  options.port = 70000;
  ModbusServer server(options, state);
  EXPECT_EQ(server.Start(), -EINVAL);
  EXPECT_STREQ(server.reason(), "modbus.port: 70000 is not a TCP port (0..65535)");
}

TEST(CellStateNames, SnakeCase) {
  EXPECT_STREQ(ToString(ResultCode::kNone), "none");
  EXPECT_STREQ(ToString(ResultCode::kMatch), "match");
  EXPECT_STREQ(ToString(ResultCode::kReject), "reject");
  EXPECT_STREQ(ToString(ResultCode::kFault), "fault");
  EXPECT_STREQ(ToString(static_cast<ResultCode>(99)), "unknown");
  EXPECT_STREQ(ToString(ErrorCode::kNone), "none");
  EXPECT_STREQ(ToString(ErrorCode::kCameraTimeout), "camera_timeout");
  EXPECT_STREQ(ToString(ErrorCode::kCameraLost), "camera_lost");
  EXPECT_STREQ(ToString(ErrorCode::kCameraConfig), "camera_config");
  EXPECT_STREQ(ToString(ErrorCode::kBadFrame), "bad_frame");
  EXPECT_STREQ(ToString(ErrorCode::kTriggerOverrun), "trigger_overrun");
  EXPECT_STREQ(ToString(ErrorCode::kReloadFailed), "reload_failed");
  EXPECT_STREQ(ToString(ErrorCode::kSourceEnded), "source_ended");
  EXPECT_STREQ(ToString(ErrorCode::kInternal), "internal");
  EXPECT_STREQ(ToString(ErrorCode::kRecordingFailed), "recording_failed");
  EXPECT_STREQ(ToString(ErrorCode::kGpioFailed), "gpio_failed");
  EXPECT_STREQ(ToString(static_cast<ErrorCode>(99)), "unknown");
}

}  // namespace
}  // namespace tribors::io
