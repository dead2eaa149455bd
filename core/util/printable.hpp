#pragma once
/// Text from outside (config strings, camera URIs) in one-line messages: where its first control
/// character is, and the text with its control characters escaped.

#include <cstddef>
#include <cstdint>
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

/// Whether `text` is well-formed UTF-8: no stray continuation byte, no truncated or overlong
/// sequence, no surrogate (U+D800..U+DFFF), nothing above U+10FFFF. (JSON output needs it.)
inline bool IsValidUtf8(std::string_view text) {
  std::size_t i = 0;
  while (i < text.size()) {
    const auto b = static_cast<unsigned char>(text[i]);
    if (b < 0x80) {
      ++i;
      continue;
    }
    std::size_t n;
    std::uint32_t cp, min;
    if ((b & 0xE0) == 0xC0) {
      n = 1, cp = b & 0x1Fu, min = 0x80;
    } else if ((b & 0xF0) == 0xE0) {
      n = 2, cp = b & 0x0Fu, min = 0x800;
    } else if ((b & 0xF8) == 0xF0) {
      n = 3, cp = b & 0x07u, min = 0x10000;
    } else {
      return false;
    }
    if (i + n >= text.size()) return false;  // truncated
    for (std::size_t k = 1; k <= n; ++k) {
      const auto c = static_cast<unsigned char>(text[i + k]);
      if ((c & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (c & 0x3Fu);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return false;
    i += n + 1;
  }
  return true;
}

/// The longest prefix of `text` of at most `max_bytes` bytes that does not cut a UTF-8 sequence.
inline std::string_view Utf8Prefix(std::string_view text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return text;
  std::size_t n = max_bytes;
  while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0u) == 0x80u)
    --n;
  return text.substr(0, n);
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
