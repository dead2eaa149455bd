#pragma once
/// Well-formed OpenCV YAML or XML documents described by bytes, for the calibration fuzz target
/// (tests/fuzz/calibration_fuzz.cpp) and for calibration_test's comparison with OpenCV's own
/// reader. Encoding: byte 0 bit 0 = XML instead of YAML, bits 1-2 = 3: the top level is a
/// sequence; then entries of [key byte, kind byte, values...] until the input ends or a key
/// byte % 6 == 5: key % 6 = image_width, image_height, camera_matrix, distortion_coefficients,
/// another key; kind % 7 = int (4 bytes), real (8 bytes, IEEE double), string, sequence (count
/// byte, reals), empty mapping, matrix (rows, cols, dt, count delta bytes, then the reals),
/// integer-looking real.

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace tribors::fuzz::calibration {

/// Reads the input front to back; zeros once it is used up.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  [[nodiscard]] bool empty() const { return at_ >= size_; }
  std::uint8_t U8() { return at_ < size_ ? data_[at_++] : 0; }
  std::uint32_t U32() {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i)
      v |= static_cast<std::uint32_t>(U8()) << (8 * i);
    return v;
  }
  double F64() {
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i)
      v |= static_cast<std::uint64_t>(U8()) << (8 * i);
    return std::bit_cast<double>(v);
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

inline std::string Real(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  if (s.find_first_of(".e") == std::string::npos) s += ".";  // a real, not an integer
  return s;
}

/// One document, YAML or XML.
class Writer {
 public:
  explicit Writer(bool xml) : xml_(xml) {}
  void Scalar(const std::string& key, const std::string& value) {
    text_ += xml_ ? "<" + key + ">" + value + "</" + key + ">\n" : key + ": " + value + "\n";
  }
  void Sequence(const std::string& key, const std::string& values) {  // space separated
    if (xml_) {
      text_ += "<" + key + ">" + values + "</" + key + ">\n";
    } else {
      std::string v = values;
      for (std::size_t i = 0; (i = v.find(' ', i)) != std::string::npos; i += 2)
        v.replace(i, 1, ", ");
      text_ += key + ": [ " + v + " ]\n";
    }
  }
  void EmptyMap(const std::string& key) {
    text_ += xml_ ? "<" + key + "></" + key + ">\n" : key + ": {}\n";
  }
  void Matrix(const std::string& key, int rows, int cols, const char* type,
              const std::string& data) {
    // A type with a channel count starts like a number: OpenCV writes it in quotes ("3d").
    const std::string dt =
        type[0] >= '0' && type[0] <= '9' ? "\"" + std::string(type) + "\"" : type;
    if (xml_) {
      text_ += "<" + key + " type_id=\"opencv-matrix\"><rows>" + std::to_string(rows) +
               "</rows><cols>" + std::to_string(cols) + "</cols><dt>" + dt + "</dt><data>" + data +
               "</data></" + key + ">\n";
    } else {
      std::string v = data;
      for (std::size_t i = 0; (i = v.find(' ', i)) != std::string::npos; i += 2)
        v.replace(i, 1, ", ");
      text_ += key + ": !!opencv-matrix\n   rows: " + std::to_string(rows) +
               "\n   cols: " + std::to_string(cols) + "\n   dt: " + dt + "\n   data: [ " + v +
               " ]\n";
    }
  }
  [[nodiscard]] std::string Document(bool top_sequence) const {
    if (xml_) return "<?xml version=\"1.0\"?>\n<opencv_storage>\n" + text_ + "</opencv_storage>\n";
    if (!top_sequence) return "%YAML:1.0\n---\n" + text_;
    std::string seq = "%YAML:1.0\n---\n";  // every entry as an item of a top-level sequence
    std::size_t start = 0;
    for (std::size_t nl; (nl = text_.find('\n', start)) != std::string::npos; start = nl + 1) {
      const std::string line = text_.substr(start, nl - start);
      seq += line.rfind("   ", 0) == 0 ? "  " : "- ";  // (no `const char* + string`: g++ 12
      seq += line;                                     // -Wrestrict false positive at -O3)
      seq += '\n';
    }
    return seq;
  }

 private:
  bool xml_;
  std::string text_;
};

inline std::string Generate(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  const std::uint8_t options = in.U8();
  Writer w((options & 1) != 0);
  static const char* const kKeys[5] = {"image_width", "image_height", "camera_matrix",
                                       "distortion_coefficients", "another_key"};
  static const char* const kTypes[9] = {"d", "f", "i", "u", "3d", "2f", "s", "c", "w"};
  for (int entry = 0; entry < 12 && !in.empty(); ++entry) {
    const int key = in.U8() % 6;
    if (key == 5) break;
    const std::string name = kKeys[key];
    switch (in.U8() % 7) {
      case 0:
        w.Scalar(name, std::to_string(static_cast<std::int32_t>(in.U32())));
        break;
      case 1:
        w.Scalar(name, Real(in.F64()));
        break;
      case 2:
        w.Scalar(name, "\"text\"");
        break;
      case 3: {
        std::string values;
        for (int i = in.U8() % 20; i > 0; --i) {
          if (!values.empty()) values += ' ';
          values += Real(in.F64());
        }
        w.Sequence(name, values.empty() ? "0." : values);
        break;
      }
      case 4:
        w.EmptyMap(name);
        break;
      case 5: {
        const int rows = in.U8() % 20, cols = in.U8() % 20;
        const char* dt = kTypes[in.U8() % 9];
        const int channels = dt[0] >= '2' && dt[0] <= '9' ? dt[0] - '0' : 1;
        const int delta = static_cast<int>(in.U8() % 5) - 2;  // data count - rows*cols*cn
        std::string values;
        for (int i = std::max(0, rows * cols * channels + delta); i > 0; --i) {
          if (!values.empty()) values += ' ';
          values += Real(in.F64());
        }
        w.Matrix(name, rows, cols, dt, values);
        break;
      }
      default:
        w.Scalar(name, std::to_string(in.U8()) + ".");
        break;
    }
  }
  return w.Document(((options >> 1) & 3) == 3);
}

}  // namespace tribors::fuzz::calibration
