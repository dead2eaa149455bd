#pragma once
/// A reader for the text files cv::FileStorage writes (YAML, XML and JSON), for calibration files.
/// OpenCV 4.6's own YAML parser loops forever on some garbage: 18 bytes of it found by a minute of
/// fuzzing (tests/data/calib/opencv_hang_*), which would stall `tribors-cell` at start or reload.
/// This reader takes time linear in the file's size, nests at most kMaxStorageDepth deep, and
/// names the line of every problem. It reads what OpenCV writes and what people edit by hand:
/// block and flow mappings and sequences, tags (`!!opencv-matrix`), quoted and plain scalars,
/// comments, `%YAML` directives and one `---` document; XML elements with `type_id` attributes,
/// `<_>` items, whitespace-separated values, comments and the five entities; any JSON.
/// Not read (a one-line refusal naming the line): YAML anchors and aliases, multi-line text
/// (`|`, `>`), `!!binary` (base64) data, a second document, and XML DTDs.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace tribors::tools {

/// Deepest nesting of collections (a calibration file needs 3: file, matrix, data).
constexpr int kMaxStorageDepth = 16;

struct StorageNode {
  enum class Kind { kInt, kReal, kString, kSeq, kMap };
  Kind kind = Kind::kString;
  int line = 0;              ///< the line where the node (in a map: its key) starts, from 1
  std::string key;           ///< in a map: the entry's key
  std::string tag;           ///< "opencv-matrix", ... (YAML `!!tag`, XML and JSON `type_id`)
  std::string text;          ///< kString: the string; numbers: the number as written
  std::int64_t integer = 0;  ///< kInt
  double real = 0.0;         ///< kReal, and kInt as a double
  std::vector<StorageNode> children;  ///< kSeq: the items; kMap: the entries, in file order

  [[nodiscard]] bool IsNumber() const { return kind == Kind::kInt || kind == Kind::kReal; }
  /// The first entry of a map named `name`, or nullptr (also when this is not a map).
  [[nodiscard]] const StorageNode* Find(std::string_view name) const;
};

/// Parses `text`, the contents of file `path`, by its first characters: `<` XML, `{` JSON,
/// anything else YAML. Throws InputError `path:line: not an OpenCV YAML file: what (expected ...)`
/// (XML, JSON alike). The result is the top-level collection.
StorageNode ReadStorage(std::string_view text, const std::string& path);

/// `text` for a one-line message: in single quotes, its first 24 characters with control
/// characters escaped, "..." when there are more (`'hello world'`, `'a\nb'`).
std::string QuotedStart(std::string_view text);

/// "YAML", "XML" or "JSON": the format ReadStorage takes `text` to be.
const char* StorageFormat(std::string_view text);

}  // namespace tribors::tools
