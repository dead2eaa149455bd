#pragma once
/// Where tests find their data. visp-images-data is installed by tools/setup-debian.sh; a test
/// that needs it fails (not skips) when it is missing, so CI can never pass by skipping.

#include <string>

namespace tribors::test {

/// The repository root.
std::string SourceDir();
/// `tests/data/<relative>` in the repository.
std::string DataPath(const std::string& relative);
/// `<visp-images-data>/ViSP-images/<relative>`.
std::string VispPath(const std::string& relative);
/// True when the visp-images-data package is installed.
bool HaveVisp();
/// A scratch directory unique to this test process (created on first use), removed when the
/// process exits normally unless TRIBORS_KEEP_TEST_FILES is set (to anything but 0).
std::string TempDir();

}  // namespace tribors::test
