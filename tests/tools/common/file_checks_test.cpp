// tools/common/file_checks: writing an output whole (WriteFileWhole) and the checks of outputs
// against inputs.
#include "tools/common/file_checks.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "tests/support/test_paths.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int FilesIn(const std::string& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir))
    ++n;
  return n;
}

// A file named PATH.tmp (here an input of the command: `refine --model m.trbm.tmp -o m.trbm`) is
// left as it is: the output goes through a new file of a unique name. The fixed PATH.tmp was
// truncated, renamed over PATH and so deleted.
TEST(FileChecks, WriteFileWholeLeavesAFileNamedLikeItsTemporaryAlone) {
  const std::string dir = test::TempDir() + "/write-whole";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string out = dir + "/m.trbm";
  std::ofstream(out + ".tmp") << "the input";
  WriteFileWhole(out, "new model", 9, "model file");
  EXPECT_EQ(Read(out), "new model");
  EXPECT_EQ(Read(out + ".tmp"), "the input");
  EXPECT_EQ(FilesIn(dir), 2);  // no temporary left behind
  struct stat st {};
  ASSERT_EQ(stat(out.c_str(), &st), 0);
  const mode_t mask = umask(0);
  umask(mask);
  EXPECT_EQ(st.st_mode & 0777, 0644 & ~mask);  // as open(..., 0644) made it, not mkstemp's 0600
  // Over an existing output: replaced whole.
  WriteFileWhole(out, "v2", 2, "model file");
  EXPECT_EQ(Read(out), "v2");
  EXPECT_EQ(FilesIn(dir), 2);
}

TEST(FileChecks, WriteFileWholeRefusesADirectoryAndLeavesNothingBehind) {
  const std::string dir = test::TempDir() + "/write-whole-dir";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/out");
  try {
    WriteFileWhole(dir + "/out", "x", 1, "model file");
    ADD_FAILURE() << "a directory was written over";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  try {
    WriteFileWhole(dir + "/missing/m.trbm", "x", 1, "model file");
    ADD_FAILURE() << "a missing directory was written into";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write the model file"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(FilesIn(dir), 1);
}

}  // namespace
}  // namespace tribors::tools
