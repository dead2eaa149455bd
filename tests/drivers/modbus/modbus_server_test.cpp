// The Modbus server's register map and request handling, driven by a libmodbus client acting as
// the PLC (plus raw ADUs where libmodbus refuses to send a bad request).
#include <gtest/gtest.h>

#include <cerrno>
#include <cstdint>
#include <memory>

#include "drivers/io/modbus_server.hpp"
#include "tests/drivers/modbus/modbus_test_support.hpp"

namespace tribors::io {
namespace {

using test::Adu;
using test::Connect;
using test::ModbusClient;
using test::Pdu;
using test::RawSocket;
using test::TestOptions;

class ModbusServerTest : public ::testing::Test {
 protected:
  void StartServer(const ModbusServerOptions& options) {
    server_ = std::make_unique<ModbusServer>(options, state_);
    ASSERT_EQ(server_->Start(), 0) << server_->reason();
    client_ = Connect(server_->port());
    ASSERT_TRUE(client_) << "connect to 127.0.0.1:" << server_->port();
  }
  void SetUp() override { StartServer(TestOptions()); }

  /// Reads one register of either table; -1 on error.
  int ReadInput(int address) {
    std::uint16_t value = 0;
    return modbus_read_input_registers(client_.get(), address, 1, &value) == 1 ? value : -1;
  }
  int ReadHolding(int address) {
    std::uint16_t value = 0;
    return modbus_read_registers(client_.get(), address, 1, &value) == 1 ? value : -1;
  }
  /// Writes the control register and expects success.
  void WriteControl(std::uint16_t value) {
    ASSERT_EQ(modbus_write_register(client_.get(), reg::kControl, value), 1)
        << modbus_strerror(errno);
  }

  CellState state_;
  std::unique_ptr<ModbusServer> server_;
  ModbusClient client_;
};

CellStatus SampleStatus() {
  CellStatus s;
  s.ready = true;
  s.online = true;
  s.result_valid = true;
  s.reject = true;
  s.acquisition_id = 0x00AB00CDU;
  s.result_id = 77;
  s.result_code = ResultCode::kReject;
  s.reject_reason = 4;
  s.job = 1;
  s.x_mm = 12.5F;
  s.rz_deg = -30.0F;
  s.score = 0.25F;
  s.frames = 123456;
  return s;
}

TEST_F(ModbusServerTest, InputRegistersAreTheEncodedImage) {
  const CellStatus status = SampleStatus();
  state_.status.Store(status);
  state_.heartbeat.store(0x12345);  // the register holds the low 16 bits
  std::uint16_t expected[reg::kInputCount];
  EncodeInputRegisters(status, 0x2345, false, 0, WordOrder::kHighFirst, expected);
  std::uint16_t got[reg::kInputCount] = {};
  ASSERT_EQ(modbus_read_input_registers(client_.get(), 0, reg::kInputCount, got), reg::kInputCount);
  for (int a = 0; a < reg::kInputCount; ++a)
    EXPECT_EQ(got[a], expected[a]) << "input " << a;
  // Every read sees the latest snapshot.
  state_.heartbeat.store(0x10001);
  EXPECT_EQ(ReadInput(reg::kHeartbeat), 1);
}

TEST_F(ModbusServerTest, HoldingMirrorEqualsInputRegisters) {
  state_.status.Store(SampleStatus());
  state_.heartbeat.store(42);
  std::uint16_t input[reg::kInputCount] = {};
  std::uint16_t mirror[reg::kInputCount] = {};
  ASSERT_EQ(modbus_read_input_registers(client_.get(), 0, reg::kInputCount, input),
            reg::kInputCount);
  ASSERT_EQ(modbus_read_registers(client_.get(), reg::kHoldingMirrorBase, reg::kInputCount, mirror),
            reg::kInputCount);
  for (int a = 0; a < reg::kInputCount; ++a)
    EXPECT_EQ(mirror[a], input[a]) << "register " << a;
  EXPECT_NE(input[reg::kStatus], 0);
  // The gap between control and the mirror reads as 0.
  std::uint16_t gap[reg::kHoldingMirrorBase - reg::kHoldingWritableCount];
  ASSERT_EQ(modbus_read_registers(client_.get(), reg::kHoldingWritableCount, 98, gap), 98);
  for (const std::uint16_t r : gap)
    EXPECT_EQ(r, 0);
}

TEST_F(ModbusServerTest, LowFirstWordOrderAppliesToTheServedImage) {
  client_.reset();
  server_->Stop();
  ModbusServerOptions options = TestOptions();
  options.word_order = WordOrder::kLowFirst;
  StartServer(options);
  state_.status.Store(SampleStatus());
  EXPECT_EQ(ReadInput(reg::kAcquisitionId), 0x00CD);
  EXPECT_EQ(ReadInput(reg::kAcquisitionId + 1), 0x00AB);
  EXPECT_EQ(ReadHolding(reg::kHoldingMirrorBase + reg::kAcquisitionId), 0x00CD);
}

TEST_F(ModbusServerTest, RisingEdgesAreCountedOnce) {
  ControlInbox& inbox = state_.control;
  WriteControl(reg::kCtlTriggerEnable);
  EXPECT_TRUE(inbox.trigger_enable.load());
  EXPECT_EQ(inbox.modbus_triggers.load(), 0U);
  WriteControl(reg::kCtlTriggerEnable | reg::kCtlTrigger);
  EXPECT_EQ(inbox.modbus_triggers.load(), 1U);
  // Holding the bit high (rewriting it) is not another edge.
  WriteControl(reg::kCtlTriggerEnable | reg::kCtlTrigger);
  WriteControl(reg::kCtlTriggerEnable | reg::kCtlTrigger);
  EXPECT_EQ(inbox.modbus_triggers.load(), 1U);
  WriteControl(reg::kCtlTriggerEnable);
  EXPECT_EQ(inbox.modbus_triggers.load(), 1U);
  WriteControl(reg::kCtlTriggerEnable | reg::kCtlTrigger);
  EXPECT_EQ(inbox.modbus_triggers.load(), 2U);

  WriteControl(reg::kCtlTriggerEnable | reg::kCtlResultAck);
  WriteControl(reg::kCtlTriggerEnable | reg::kCtlResultAck);
  EXPECT_EQ(inbox.acks.load(), 1U);
  WriteControl(reg::kCtlClearError);
  EXPECT_EQ(inbox.clear_errors.load(), 1U);
  EXPECT_FALSE(inbox.trigger_enable.load());
  EXPECT_EQ(inbox.modbus_triggers.load(), 2U);
  EXPECT_EQ(inbox.acks.load(), 1U);
  WriteControl(0);
  EXPECT_EQ(ReadHolding(reg::kControl), 0);
  EXPECT_EQ(inbox.gpio_triggers.load(), 0U);
}

TEST_F(ModbusServerTest, MultiRegisterWriteSetsJobAndControlAndReadsBack) {
  const std::uint16_t values[2] = {reg::kCtlTriggerEnable | reg::kCtlTrigger, 3};
  ASSERT_EQ(modbus_write_registers(client_.get(), reg::kControl, 2, values), 2);
  EXPECT_EQ(state_.control.job.load(), 3);
  EXPECT_TRUE(state_.control.trigger_enable.load());
  EXPECT_EQ(state_.control.modbus_triggers.load(), 1U);
  std::uint16_t back[2] = {};
  ASSERT_EQ(modbus_read_registers(client_.get(), reg::kControl, 2, back), 2);
  EXPECT_EQ(back[0], values[0]);
  EXPECT_EQ(back[1], 3);
  ASSERT_EQ(modbus_write_register(client_.get(), reg::kJobSelect, 0), 1);
  EXPECT_EQ(state_.control.job.load(), 0);
  EXPECT_EQ(ReadHolding(reg::kJobSelect), 0);
}

TEST_F(ModbusServerTest, TriggerAckFollowsTheBitAndTheLoop) {
  WriteControl(reg::kCtlTriggerEnable | reg::kCtlTrigger);
  ASSERT_EQ(state_.control.modbus_triggers.load(), 1U);
  EXPECT_EQ(ReadInput(reg::kStatus) & reg::kStTriggerAck, 0);  // the loop has not taken it
  CellStatus status;
  status.triggers_taken = 1;
  status.busy = true;
  state_.status.Store(status);
  EXPECT_EQ(ReadInput(reg::kStatus), reg::kStTriggerAck | reg::kStBusy);
  EXPECT_EQ(ReadHolding(reg::kHoldingMirrorBase + reg::kStatus), reg::kStTriggerAck | reg::kStBusy);
  WriteControl(reg::kCtlTriggerEnable);  // PLC clears TRIGGER
  EXPECT_EQ(ReadInput(reg::kStatus), reg::kStBusy);
}

TEST_F(ModbusServerTest, WriteAndReadMultipleWritesFirst) {
  CellStatus status;
  status.triggers_taken = 1;
  state_.status.Store(status);
  const std::uint16_t control = reg::kCtlTriggerEnable | reg::kCtlTrigger;
  std::uint16_t read[3] = {};
  ASSERT_EQ(modbus_write_and_read_registers(client_.get(), reg::kControl, 1, &control,
                                            reg::kHoldingMirrorBase, 3, read),
            3)
      << modbus_strerror(errno);
  EXPECT_EQ(state_.control.modbus_triggers.load(), 1U);
  EXPECT_EQ(read[reg::kStatus], reg::kStTriggerAck);
  ASSERT_EQ(
      modbus_write_and_read_registers(client_.get(), reg::kJobSelect, 1, &control, 0, 2, read), 2);
  EXPECT_EQ(read[0], control);
  EXPECT_EQ(read[1], 3);
  // Writing the mirror through 23 is refused like any other write.
  EXPECT_EQ(modbus_write_and_read_registers(client_.get(), reg::kHoldingMirrorBase, 1, &control, 0,
                                            2, read),
            -1);
  EXPECT_EQ(errno, EMBXILADD);
}

TEST_F(ModbusServerTest, WritesOutsideControlAreIllegalAddressAndChangeNothing) {
  state_.status.Store(SampleStatus());
  const int mirror_before = ReadHolding(reg::kHoldingMirrorBase);
  for (const int address : {reg::kHoldingWritableCount, 50, reg::kHoldingMirrorBase,
                            reg::kHoldingCount - 1, reg::kHoldingCount, 0xFFFF}) {
    EXPECT_EQ(modbus_write_register(client_.get(), address, 1), -1) << address;
    EXPECT_EQ(errno, EMBXILADD) << address;
  }
  // A multi-register write that spills past the job register is refused as a whole.
  const std::uint16_t values[2] = {2, 1};
  EXPECT_EQ(modbus_write_registers(client_.get(), reg::kJobSelect, 2, values), -1);
  EXPECT_EQ(errno, EMBXILADD);
  const std::uint16_t three[3] = {reg::kCtlTrigger, 1, 1};
  EXPECT_EQ(modbus_write_registers(client_.get(), reg::kControl, 3, three), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(state_.control.job.load(), 0);
  EXPECT_EQ(state_.control.modbus_triggers.load(), 0U);
  EXPECT_EQ(ReadHolding(reg::kHoldingMirrorBase), mirror_before);
  EXPECT_EQ(ReadHolding(reg::kControl), 0);
  EXPECT_EQ(ReadHolding(reg::kJobSelect), 0);
}

TEST_F(ModbusServerTest, InvalidControlBitsAndJobsAreIllegalValueAndChangeNothing) {
  WriteControl(reg::kCtlTriggerEnable);
  EXPECT_EQ(modbus_write_register(client_.get(), reg::kControl, 0x0010), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  EXPECT_EQ(modbus_write_register(client_.get(), reg::kControl, 0x8003), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  EXPECT_EQ(modbus_write_register(client_.get(), reg::kJobSelect, 4), -1);  // job_count = 4
  EXPECT_EQ(errno, EMBXILVAL);
  // All or nothing: a valid control word next to an invalid job changes neither.
  const std::uint16_t values[2] = {reg::kCtlTriggerEnable | reg::kCtlTrigger, 9};
  EXPECT_EQ(modbus_write_registers(client_.get(), reg::kControl, 2, values), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  EXPECT_EQ(state_.control.modbus_triggers.load(), 0U);
  EXPECT_EQ(state_.control.job.load(), 0);
  EXPECT_TRUE(state_.control.trigger_enable.load());
  EXPECT_EQ(ReadHolding(reg::kControl), reg::kCtlTriggerEnable);
  EXPECT_EQ(ReadHolding(reg::kJobSelect), 0);
  const ModbusStats stats = server_->stats();
  EXPECT_EQ(stats.exceptions, 4U);
  EXPECT_EQ(stats.requests, 7U);
}

TEST_F(ModbusServerTest, ReadsOutsideTheMapAreIllegalAddress) {
  std::uint16_t buffer[125];
  EXPECT_EQ(modbus_read_input_registers(client_.get(), reg::kInputCount, 1, buffer), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_input_registers(client_.get(), reg::kInputCount - 1, 2, buffer), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_registers(client_.get(), reg::kHoldingCount, 1, buffer), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_registers(client_.get(), 150, 51, buffer), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_registers(client_.get(), 75, 125, buffer), 125);  // 75..199 is fine
  EXPECT_EQ(modbus_read_input_registers(client_.get(), reg::kInputCount - 1, 1, buffer), 1);
}

TEST_F(ModbusServerTest, CoilsDiscretesAndOtherFunctionsAreIllegalFunction) {
  std::uint8_t bits[8];
  EXPECT_EQ(modbus_read_bits(client_.get(), 0, 8, bits), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_read_input_bits(client_.get(), 0, 8, bits), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_write_bit(client_.get(), 0, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_write_bits(client_.get(), 0, 8, bits), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(modbus_mask_write_register(client_.get(), 0, 0xFFFF, 0x0001), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  std::uint8_t id[64];
  EXPECT_EQ(modbus_report_slave_id(client_.get(), sizeof id, id), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(state_.control.modbus_triggers.load(), 0U);
  EXPECT_GE(ReadInput(reg::kStatus), 0);  // the connection is still fine
}

// A function code with its high bit set (the codes of exception replies) gets exception 01 with
// the code as sent, a well-formed exception frame; libmodbus' own reply added 0x80 in one byte
// (0x83 -> 0x03) and so answered with a broken FC 03 reply.
TEST_F(ModbusServerTest, FunctionCodesOfTheExceptionRangeGetIllegalFunctionWithTheirCode) {
  RawSocket raw(server_->port());
  ASSERT_GE(raw.fd(), 0);
  std::uint16_t transaction = 40;
  for (const std::uint8_t function : {0x80, 0x83, 0x90, 0xFF}) {
    ASSERT_TRUE(raw.Send(Adu(transaction, 255, {function, 0, 0, 0, 1})));
    const std::vector<std::uint8_t> reply = raw.Receive(9, 1000);
    ASSERT_EQ(reply.size(), 9U) << int{function};
    EXPECT_EQ(reply[0] << 8 | reply[1], transaction);
    EXPECT_EQ(reply[2] << 8 | reply[3], 0);  // protocol id
    EXPECT_EQ(reply[4] << 8 | reply[5], 3);  // length: unit, function, code
    EXPECT_EQ(reply[6], 255);
    EXPECT_EQ(reply[7], function);
    EXPECT_EQ(reply[8], MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    ++transaction;
  }
  EXPECT_GE(ReadInput(reg::kStatus), 0);  // the connection is still fine
  EXPECT_EQ(server_->stats().malformed, 0U);
}

TEST_F(ModbusServerTest, BadQuantitiesAndLengthsAreIllegalValueOnAnOpenConnection) {
  RawSocket raw(server_->port());
  ASSERT_GE(raw.fd(), 0);
  struct Case {
    std::vector<std::uint8_t> pdu;
    const char* what;
  };
  const Case cases[] = {
      {Pdu(0x03, 0, 0), "read of 0 registers"},
      {Pdu(0x04, 0, 126), "read of 126 registers"},
      {{0x03, 0, 0, 0, 1, 0}, "read with a trailing byte"},
      {{0x06, 0, 0, 0}, "short write single"},
      {{0x10, 0, 0, 0, 1, 4, 0, 1, 0, 0}, "byte count != 2 * quantity"},
      {{0x10, 0, 0, 0, 2, 4, 0, 1, 0}, "values shorter than the byte count"},
      {{0x10, 0, 0, 0, 0, 0}, "write of 0 registers"},
      {{0x17, 0, 0, 0, 1, 0, 0, 0, 1, 2, 0}, "23 with a missing value byte"},
  };
  std::uint16_t transaction = 1;
  for (const Case& c : cases) {
    ASSERT_TRUE(raw.Send(Adu(transaction, 255, c.pdu))) << c.what;
    const std::vector<std::uint8_t> reply = raw.Receive(9, 1000);
    ASSERT_EQ(reply.size(), 9U) << c.what;
    EXPECT_EQ(reply[0] << 8 | reply[1], transaction) << c.what;
    EXPECT_EQ(reply[7], c.pdu[0] | 0x80) << c.what;
    EXPECT_EQ(reply[8], MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE) << c.what;
    ++transaction;
  }
  EXPECT_EQ(state_.control.modbus_triggers.load(), 0U);
  EXPECT_EQ(server_->stats().malformed, 0U);
}

TEST_F(ModbusServerTest, UnitIdsOtherThanOursZeroAnd255GetGatewayTargetFailed) {
  client_.reset();
  server_->Stop();
  ModbusServerOptions options = TestOptions();
  options.unit_id = 17;
  StartServer(options);
  for (const int unit : {17, 0, 255}) {
    ModbusClient plc = test::Connect(server_->port(), unit);
    ASSERT_TRUE(plc);
    std::uint16_t value = 0;
    EXPECT_EQ(modbus_read_input_registers(plc.get(), reg::kStatus, 1, &value), 1)
        << "unit " << unit << ": " << modbus_strerror(errno);
  }
  ModbusClient other = test::Connect(server_->port(), 18);
  ASSERT_TRUE(other);
  std::uint16_t value = 0;
  EXPECT_EQ(modbus_read_input_registers(other.get(), reg::kStatus, 1, &value), -1);
  EXPECT_EQ(errno, EMBXGTAR);
  EXPECT_EQ(modbus_write_register(other.get(), reg::kControl, reg::kCtlTrigger), -1);
  EXPECT_EQ(errno, EMBXGTAR);
  EXPECT_EQ(state_.control.modbus_triggers.load(), 0U);
}

TEST_F(ModbusServerTest, JobRegisterStartsFromTheInbox) {
  client_.reset();
  server_->Stop();
  state_.control.job.store(2);
  StartServer(TestOptions());
  EXPECT_EQ(ReadHolding(reg::kJobSelect), 2);
  EXPECT_EQ(ReadHolding(reg::kControl), 0);
}

TEST_F(ModbusServerTest, StatsCountRequestsAndConnections) {
  std::uint16_t value = 0;
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(modbus_read_input_registers(client_.get(), 0, 1, &value), 1);
  EXPECT_EQ(modbus_read_input_registers(client_.get(), 500, 1, &value), -1);
  const ModbusStats stats = server_->stats();
  EXPECT_EQ(stats.requests, 6U);
  EXPECT_EQ(stats.exceptions, 1U);
  EXPECT_EQ(stats.connections, 1U);
  EXPECT_EQ(stats.clients, 1);
  EXPECT_EQ(stats.refused, 0U);
  EXPECT_EQ(stats.dropped, 0U);
  EXPECT_EQ(stats.malformed, 0U);
  client_.reset();
  EXPECT_TRUE(test::WaitUntil([&] { return server_->stats().clients == 0; }, 1000));
  EXPECT_EQ(server_->stats().dropped, 0U);  // the client closed, not us
}

TEST_F(ModbusServerTest, StartTwiceIsRefusedAndStopIsIdempotent) {
  EXPECT_EQ(server_->Start(), -EBUSY);
  EXPECT_STREQ(server_->reason(), "modbus: already started");
  server_->Stop();
  server_->Stop();
  EXPECT_EQ(server_->Start(), 0) << server_->reason();
  EXPECT_STREQ(server_->reason(), "");
  ModbusClient again = test::Connect(server_->port());
  ASSERT_TRUE(again);
  EXPECT_EQ(modbus_write_register(again.get(), reg::kControl, reg::kCtlTriggerEnable), 1);
}

TEST(ModbusServerStart, BindFailureNamesTheAddress) {
  CellState state;
  ModbusServer first(TestOptions(), state);
  ASSERT_EQ(first.Start(), 0) << first.reason();
  ModbusServerOptions options = TestOptions();
  options.port = first.port();
  ModbusServer second(options, state);
  EXPECT_EQ(second.Start(), -EADDRINUSE);
  const std::string expected = "modbus: cannot bind 127.0.0.1:" + std::to_string(first.port());
  EXPECT_EQ(std::string(second.reason()).rfind(expected, 0), 0U) << second.reason();
}

}  // namespace
}  // namespace tribors::io
