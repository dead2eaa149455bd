#pragma once
/// Text from outside (config strings, camera URIs) in one-line messages: where its first control
/// character is, and the text with its control characters escaped.

#include <cstddef>
#include <string>
#include <string_view>

namespace tribors {

/// Whether byte `c` is a control character: below 0x20, or DEL. Bytes from 0x80 (UTF-8) are text.
inline bool IsControlByte(char c) {
  const auto b = static_cast<unsigned char>(c);
  return b < 0x20 || b == 0x7F;
}

/// The index of the first control character of `text`, or std::string_view::npos.
inline std::size_t FirstControl(std::string_view text) {
  for (std::size_t i = 0; i < text.size(); ++i)
    if (IsControlByte(text[i])) return i;
  return std::string_view::npos;
}

/// `text` with each control character written as \n, \r, \t or \xNN (so it stays on one line).
inline std::string EscapeControl(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    if (!IsControlByte(c)) {
      out.push_back(c);
    } else if (c == '\n') {
      out.append("\\n");
    } else if (c == '\r') {
      out.append("\\r");
    } else if (c == '\t') {
      out.append("\\t");
    } else {
      constexpr char kHex[] = "0123456789abcdef";
      const auto b = static_cast<unsigned char>(c);
      out.append("\\x");
      out.push_back(kHex[b >> 4]);
      out.push_back(kHex[b & 15]);
    }
  }
  return out;
}

}  // namespace tribors
