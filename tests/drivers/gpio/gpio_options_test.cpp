// GpioOptions::IsValid: every rejected field is named in the message.
#include <gtest/gtest.h>

#include <string>

#include "drivers/io/gpio.hpp"

namespace tribors::io {
namespace {

GpioOptions Gpiod() {
  GpioOptions o;
  o.backend = "gpiod";
  o.trigger.offset = 0;
  o.outputs[static_cast<int>(GpioOutput::kReady)].offset = 1;
  o.outputs[static_cast<int>(GpioOutput::kPass)].name = "PASS_OUT";
  o.outputs[static_cast<int>(GpioOutput::kReject)].offset = 3;
  o.outputs[static_cast<int>(GpioOutput::kReject)].active_low = true;
  return o;
}

std::string Error(const GpioOptions& o) {
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  return error;
}

TEST(GpioOptions, DefaultsAndATypicalCellAreValid) {
  std::string error;
  EXPECT_TRUE(GpioOptions{}.IsValid(&error)) << error;
  EXPECT_TRUE(Gpiod().IsValid(&error)) << error;
  EXPECT_TRUE(Gpiod().IsValid(nullptr));
}

TEST(GpioOptions, Backend) {
  GpioOptions o;
  o.backend = "sysfs";
  EXPECT_EQ(Error(o), "gpio.backend: \"sysfs\" is not one of none, gpiod");
  o = Gpiod();
  o.chip.clear();
  EXPECT_EQ(Error(o), "gpio.chip: is empty (backend gpiod needs a chip name, path or number)");
}

TEST(GpioOptions, Ranges) {
  GpioOptions o;
  o.debounce_us = 2'000'000;
  EXPECT_EQ(Error(o), "gpio.debounce_us: 2000000 is out of range (0..1000000)");
  o.debounce_us = -1;
  EXPECT_EQ(Error(o), "gpio.debounce_us: -1 is out of range (0..1000000)");
  o.debounce_us = 0;
  EXPECT_TRUE(o.IsValid(nullptr));
  o.debounce_us = 1'000'000;
  EXPECT_TRUE(o.IsValid(nullptr));
  o.pulse_ms = 0;
  EXPECT_EQ(Error(o), "gpio.pulse_ms: 0 is out of range (1..10000)");
  o.pulse_ms = 10'001;
  EXPECT_EQ(Error(o), "gpio.pulse_ms: 10001 is out of range (1..10000)");
  o.pulse_ms = 10'000;
  EXPECT_TRUE(o.IsValid(nullptr));
  o.trigger_edge = static_cast<GpioEdge>(9);
  EXPECT_EQ(Error(o), "gpio.trigger_edge: 9 is not one of rising, falling, both");
}

TEST(GpioOptions, Lines) {
  GpioOptions o = Gpiod();
  o.trigger.name = "TRIG";
  EXPECT_EQ(Error(o), "gpio.trigger: both offset 0 and name \"TRIG\" are given (give one)");
  o = Gpiod();
  o.outputs[static_cast<int>(GpioOutput::kFault)].offset = -2;
  EXPECT_EQ(Error(o), "gpio.fault.offset: -2 is out of range (>= 0, or -1 = not connected)");
  o = Gpiod();
  o.outputs[static_cast<int>(GpioOutput::kBusy)].offset = 3;
  EXPECT_EQ(Error(o), "gpio.reject.offset: 3 is already used by gpio.busy");
  o = Gpiod();
  o.outputs[static_cast<int>(GpioOutput::kFault)].offset = 0;
  EXPECT_EQ(Error(o), "gpio.fault.offset: 0 is already used by gpio.trigger");
  o = Gpiod();
  o.trigger.offset = -1;
  o.trigger.name = "PASS_OUT";
  EXPECT_EQ(Error(o), "gpio.pass.name: \"PASS_OUT\" is already used by gpio.trigger");
}

TEST(GpioOutputNames, MatchTheConfigKeys) {
  EXPECT_STREQ(ToString(GpioOutput::kReady), "ready");
  EXPECT_STREQ(ToString(GpioOutput::kBusy), "busy");
  EXPECT_STREQ(ToString(GpioOutput::kPass), "pass");
  EXPECT_STREQ(ToString(GpioOutput::kReject), "reject");
  EXPECT_STREQ(ToString(GpioOutput::kFault), "fault");
  EXPECT_STREQ(ToString(GpioOutput::kCount), "unknown");
}

}  // namespace
}  // namespace tribors::io
