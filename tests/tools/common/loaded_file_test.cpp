// LoadedFile: a file read into memory of its own. A model copied over the one in use (as an
// operator deploys a new model before the cell's reload) or truncated under it changes nothing
// in the copy; the map it replaced ended tribors-cell with SIGBUS at the next frame.
#include "tools/common/loaded_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "tests/support/test_paths.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

std::string Write(const std::string& name, const std::vector<std::uint8_t>& bytes) {
  const std::string path = test::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
  return path;
}

TEST(LoadedFile, TheCopyOutlivesTheFileBeingTruncatedOrRewritten) {
  std::vector<std::uint8_t> bytes(3 * 4096 + 17);
  for (std::size_t i = 0; i < bytes.size(); ++i)
    bytes[i] = static_cast<std::uint8_t>(i * 7);
  const std::string path = Write("loaded.bin", bytes);
  const LoadedFile file(path);
  ASSERT_EQ(file.bytes().size(), bytes.size());
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(file.bytes().data()) % 4096, 0u);
  ASSERT_EQ(::truncate(path.c_str(), 100), 0);  // a map would give SIGBUS past byte 4096 now
  Write("loaded.bin", {1, 2, 3});
  EXPECT_TRUE(std::equal(bytes.begin(), bytes.end(), file.bytes().begin()));
}

TEST(LoadedFile, TooLargeEmptyAndNotAFile) {
  const std::string path = Write("loaded_big.bin", std::vector<std::uint8_t>(5000, 9));
  try {
    const LoadedFile file(path, 4999);
    ADD_FAILURE() << "a file over the bound was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("5000 bytes: expected at most 4999"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(LoadedFile(path, 5000).bytes().size(), 5000u);
  EXPECT_TRUE(LoadedFile(Write("loaded_empty.bin", {})).bytes().empty());
  EXPECT_THROW(LoadedFile{test::TempDir()}, InputError);  // (braces: not a declaration)
  const std::string fifo = test::TempDir() + "/loaded.fifo";
  ::unlink(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THROW(LoadedFile{fifo}, InputError);  // refused at once, not a wait for a writer
  EXPECT_THROW(LoadedFile(test::TempDir() + "/no such file"), InputError);
}

}  // namespace
}  // namespace tribors::tools
