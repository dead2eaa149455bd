#pragma once
/// The headers most tests include, precompiled once per build tree and used by every test
/// executable (tests/CMakeLists.txt, TRIBORS_TEST_PCH): parsing them took a third of a test
/// file's compile time. A test still includes what it uses; this file only makes it faster.
/// Add a header here only if most tests include it.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
