// Gpio against the kernel's gpio-sim (Linux >= 5.17): a simulated chip created through configfs,
// whose input levels the test drives (sim_gpioN/pull) and whose output levels it reads
// (sim_gpioN/value). Skips with the reason when gpio-sim is not available: as root,
//   modprobe gpio-sim && mount -t configfs none /sys/kernel/config   (if not mounted)
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

#include "drivers/io/gpio.hpp"

namespace tribors::io {
namespace {

using namespace std::chrono_literals;

constexpr const char* kConfigfs = "/sys/kernel/config/gpio-sim";
constexpr int kLines = 8;
constexpr int kPassNamedLine = 5;  // named "PASS_OUT"

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  out.flush();
  return static_cast<bool>(out);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::string s;
  std::getline(in, s);
  return s;
}

class GpioSim : public ::testing::Test {
 protected:
  void SetUp() override {
    struct stat st {};
    if (stat(kConfigfs, &st) != 0)
      GTEST_SKIP() << "no gpio-sim (" << kConfigfs
                   << " absent): as root run `modprobe gpio-sim` (and mount configfs on "
                      "/sys/kernel/config) to run the tests against a simulated chip";
    dir_ = std::string(kConfigfs) + "/tribors-test-" + std::to_string(getpid());
    if (mkdir(dir_.c_str(), 0755) != 0) {
      const int err = errno;
      dir_.clear();
      GTEST_SKIP() << "cannot create a gpio-sim device in " << kConfigfs << ": "
                   << std::strerror(err) << " (needs root)";
    }
    bank_ = dir_ + "/bank0";
    line_ = bank_ + "/line" + std::to_string(kPassNamedLine);
    ASSERT_EQ(mkdir(bank_.c_str(), 0755), 0);
    ASSERT_TRUE(WriteFile(bank_ + "/num_lines", std::to_string(kLines)));
    ASSERT_EQ(mkdir(line_.c_str(), 0755), 0);
    ASSERT_TRUE(WriteFile(line_ + "/name", "PASS_OUT"));
    ASSERT_TRUE(WriteFile(dir_ + "/live", "1"));
    chip_ = ReadFile(bank_ + "/chip_name");
    const std::string dev = ReadFile(dir_ + "/dev_name");
    ASSERT_FALSE(chip_.empty());
    sysfs_ = "/sys/devices/platform/" + dev + "/" + chip_;
    std::printf("gpio-sim chip %s (%s)\n", chip_.c_str(), sysfs_.c_str());
  }
  void TearDown() override {
    if (dir_.empty()) return;
    WriteFile(dir_ + "/live", "0");
    rmdir(line_.c_str());
    rmdir(bank_.c_str());
    rmdir(dir_.c_str());
  }
  void Pull(int offset, bool up) {
    ASSERT_TRUE(WriteFile(sysfs_ + "/sim_gpio" + std::to_string(offset) + "/pull",
                          up ? "pull-up" : "pull-down"));
  }
  int Value(int offset) {
    const std::string v = ReadFile(sysfs_ + "/sim_gpio" + std::to_string(offset) + "/value");
    return v.empty() ? -1 : std::stoi(v);
  }
  GpioOptions Options() const {
    GpioOptions o;
    o.backend = "gpiod";
    o.chip = chip_;
    o.trigger.offset = 0;
    o.debounce_us = 5000;
    o.outputs[static_cast<int>(GpioOutput::kReady)].offset = 1;
    o.outputs[static_cast<int>(GpioOutput::kReject)].offset = 2;
    o.outputs[static_cast<int>(GpioOutput::kReject)].active_low = true;
    o.outputs[static_cast<int>(GpioOutput::kPass)].name = "PASS_OUT";
    o.pulse_ms = 50;
    return o;
  }
  /// Polls `done` for up to 1 s.
  template <typename F>
  static bool Eventually(F done) {
    for (int i = 0; i < 200; ++i) {
      if (done()) return true;
      std::this_thread::sleep_for(5ms);
    }
    return done();
  }

  std::string dir_, bank_, line_, chip_, sysfs_;
};

TEST_F(GpioSim, DebouncedTriggerEdgesAreCounted) {
  Pull(0, false);
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  Pull(0, true);
  EXPECT_TRUE(Eventually([&] { return gpio.triggers() == 1; })) << gpio.triggers();
  EXPECT_EQ(state.control.gpio_triggers.load(), 1U);
  Pull(0, false);  // the falling edge is accepted, not a trigger
  std::this_thread::sleep_for(30ms);
  EXPECT_EQ(gpio.triggers(), 1U);
  // A glitch much shorter than the 5 ms window.
  Pull(0, true);
  Pull(0, false);
  std::this_thread::sleep_for(30ms);
  EXPECT_EQ(gpio.triggers(), 1U);
  EXPECT_GE(gpio.bounces(), 2U);
  EXPECT_EQ(gpio.error(), 0);
}

TEST_F(GpioSim, OutputsStartInactiveAndPulsesEndOnTime) {
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  EXPECT_EQ(Value(1), 0);
  EXPECT_EQ(Value(2), 1);  // active_low: inactive is high
  EXPECT_EQ(Value(kPassNamedLine), 0);
  gpio.Set(GpioOutput::kReady, true);
  EXPECT_TRUE(Eventually([&] { return Value(1) == 1; }));
  const auto start = std::chrono::steady_clock::now();
  gpio.Pulse(GpioOutput::kPass);
  gpio.Pulse(GpioOutput::kReject);
  EXPECT_TRUE(Eventually([&] { return Value(kPassNamedLine) == 1; }));
  EXPECT_EQ(Value(2), 0);
  EXPECT_TRUE(Eventually([&] { return Value(kPassNamedLine) == 0 && Value(2) == 1; }));
  const auto width = std::chrono::steady_clock::now() - start;
  EXPECT_GE(width, 45ms);
  EXPECT_LT(width, 200ms);
  gpio.Stop();
  EXPECT_EQ(Value(1), 0);  // inactive again after Stop
}

TEST_F(GpioSim, UnknownLineNameIsNamedInTheReason) {
  CellState state;
  GpioOptions o = Options();
  o.outputs[static_cast<int>(GpioOutput::kFault)].name = "NOPE";
  Gpio gpio(o, state);
  EXPECT_EQ(gpio.Start(), -ENOENT);
  EXPECT_EQ(std::string(gpio.reason()), "gpio.fault: line \"NOPE\" not found on " + chip_);
  o = Options();
  o.outputs[static_cast<int>(GpioOutput::kFault)].offset = 40;
  Gpio gpio2(o, state);
  EXPECT_EQ(gpio2.Start(), -ENOENT);
  EXPECT_EQ(std::string(gpio2.reason()),
            "gpio.fault: line 40 not found on " + chip_ + " (it has 8 lines)");
}

}  // namespace
}  // namespace tribors::io
