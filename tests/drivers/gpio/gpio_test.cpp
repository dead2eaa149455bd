// Gpio without kernel devices: backend "none", invalid options and a chip that does not exist.
#include "drivers/io/gpio.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cerrno>
#include <string>

namespace tribors::io {
namespace {

TEST(GpioNone, StartsAndDoesNothing) {
  CellState state;
  GpioOptions options;  // backend "none"
  options.trigger.offset = 0;
  options.outputs[static_cast<int>(GpioOutput::kPass)].offset = 1;
  Gpio gpio(options, state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  EXPECT_STREQ(gpio.reason(), "");
  for (int i = 0; i < static_cast<int>(GpioOutput::kCount); ++i) {
    gpio.Set(static_cast<GpioOutput>(i), true);
    gpio.Pulse(static_cast<GpioOutput>(i));
  }
  gpio.Set(GpioOutput::kCount, true);  // out of range: ignored
  EXPECT_EQ(gpio.triggers(), 0U);
  EXPECT_EQ(gpio.bounces(), 0U);
  EXPECT_EQ(gpio.error(), 0);
  EXPECT_EQ(state.control.gpio_triggers.load(), 0U);
  gpio.Stop();
  gpio.Stop();  // twice is fine
  EXPECT_EQ(gpio.Start(), 0);
}

TEST(GpioNone, DestroyedWithoutStart) {
  CellState state;
  Gpio gpio(GpioOptions{}, state);
}

TEST(Gpio, InvalidOptionsAreRefusedByStart) {
  CellState state;
  GpioOptions options;
  options.backend = "gpiod";
  options.pulse_ms = 0;
  Gpio gpio(options, state);
  EXPECT_EQ(gpio.Start(), -EINVAL);
  EXPECT_STREQ(gpio.reason(), "gpio.pulse_ms: 0 is out of range (1..10000)");
}

TEST(GpiodBackend, MissingChipByNameIsAClearError) {
  CellState state;
  GpioOptions options;
  options.backend = "gpiod";
  options.chip = "gpiochip7";
  options.trigger.offset = 0;
  options.outputs[static_cast<int>(GpioOutput::kPass)].name = "PASS_OUT";
  Gpio gpio(options, state);
  if (access("/dev/gpiochip7", F_OK) == 0) GTEST_SKIP() << "/dev/gpiochip7 exists here";
  EXPECT_EQ(gpio.Start(), -ENOENT);
  EXPECT_STREQ(gpio.reason(), "gpio: chip \"gpiochip7\": No such file or directory");
  // Still usable: posting outputs after a failed Start does nothing, Stop is harmless.
  gpio.Set(GpioOutput::kReady, true);
  gpio.Pulse(GpioOutput::kPass);
  gpio.Stop();
  EXPECT_EQ(gpio.triggers(), 0U);
}

TEST(GpiodBackend, MissingChipByPathAndNumber) {
  CellState state;
  for (const std::string chip : {"/dev/gpiochip42", "42"}) {
    GpioOptions options;
    options.backend = "gpiod";
    options.chip = chip;
    Gpio gpio(options, state);
    EXPECT_EQ(gpio.Start(), -ENOENT) << chip;
    EXPECT_EQ(std::string(gpio.reason()), "gpio: chip \"" + chip + "\": No such file or directory");
  }
}

TEST(GpiodBackend, NonGpioDeviceIsRefused) {
  CellState state;
  GpioOptions options;
  options.backend = "gpiod";
  options.chip = "/dev/null";
  Gpio gpio(options, state);
  const int rc = gpio.Start();
  EXPECT_LT(rc, 0);
  const std::string reason = gpio.reason();
  EXPECT_EQ(reason.rfind("gpio: chip \"/dev/null\": ", 0), 0U) << reason;
  std::printf("/dev/null as chip: %d, %s\n", rc, reason.c_str());
}

}  // namespace
}  // namespace tribors::io
