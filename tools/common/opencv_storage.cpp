#include "tools/common/opencv_storage.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <utility>

#include "core/util/printable.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {

std::string QuotedStart(std::string_view text) {
  constexpr std::size_t kShown = 24;
  // (appended, not `"'" + ...`: g++ 12 warns -Wrestrict on that at -O3, a false positive)
  std::string out(1, '\'');
  out.append(EscapeControl(text.substr(0, kShown)));
  out.append(text.size() > kShown ? "...'" : "'");
  return out;
}

const StorageNode* StorageNode::Find(std::string_view name) const {
  if (kind != Kind::kMap) return nullptr;
  for (const StorageNode& c : children)
    if (c.key == name) return &c;
  return nullptr;
}

namespace {

using Kind = StorageNode::Kind;

bool IsDigit(char c) {
  return c >= '0' && c <= '9';
}
bool IsAlnum(char c) {
  return IsDigit(c) || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return out;
}

/// The rest of the line from `s` on, quoted for a message (QuotedStart).
std::string Snippet(std::string_view s) {
  return QuotedStart(s.substr(0, std::min(s.find_first_of("\r\n"), s.size())));
}

/// A scalar's kind from its text, by OpenCV's rule: a number starts with a digit, a sign and a
/// digit or '.', or '.' and a letter or digit (`.nan`, `.inf`); it is an integer when it is only
/// digits. Text that starts like a number must be one, as in OpenCV (`640abc`, `3d`: a string
/// like that is written in quotes); integers are decimal (OpenCV would read `010` as octal 8 and
/// `0x10` as 16, which no calibration means). `fail_prefix`: the message's start.
StorageNode Scalar(std::string_view text, int line, const std::string& path,
                   const std::string& fail_prefix) {
  auto fail = [&](const std::string& what) {
    throw InputError(Where(path, line, fail_prefix + Snippet(text) + what));
  };
  StorageNode n;
  n.kind = Kind::kString;
  n.line = line;
  n.text = std::string(text);
  if (text.empty()) return n;
  const char c = text[0], d = text.size() > 1 ? text[1] : '\0';
  const bool number_like = IsDigit(c) || ((c == '-' || c == '+') && (IsDigit(d) || d == '.')) ||
                           (c == '.' && IsAlnum(d));
  if (!number_like) return n;
  std::string_view body = text;
  if (body[0] == '+') body.remove_prefix(1);
  const std::string_view digits = body[0] == '-' ? body.substr(1) : body;
  if (!digits.empty() && std::all_of(digits.begin(), digits.end(), IsDigit)) {
    if (digits.size() > 1 && digits[0] == '0')
      fail(" has a leading zero (expected a decimal integer; OpenCV would read it as octal)");
    std::int64_t v = 0;
    const auto [end, ec] = std::from_chars(body.data(), body.data() + body.size(), v);
    if (ec != std::errc() || end != body.data() + body.size())
      fail(" is out of range (expected a 64-bit integer)");
    n.kind = Kind::kInt;
    n.integer = v;
    n.real = static_cast<double>(v);
    return n;
  }
  const std::string lower = Lower(text);
  if (lower == ".nan" || lower == "+.nan" || lower == "-.nan") {
    n.kind = Kind::kReal;
    n.real = std::numeric_limits<double>::quiet_NaN();
    return n;
  }
  if (lower == ".inf" || lower == "+.inf" || lower == "-.inf") {
    n.kind = Kind::kReal;
    n.real = lower[0] == '-' ? -std::numeric_limits<double>::infinity()
                             : std::numeric_limits<double>::infinity();
    return n;
  }
  double v = 0.0;
  const auto [end, ec] =
      std::from_chars(body.data(), body.data() + body.size(), v, std::chars_format::general);
  if (end != body.data() + body.size() ||
      (ec != std::errc() && ec != std::errc::result_out_of_range))
    fail(" is not a number (a string that starts like one is written in quotes)");
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves v unset out of range; OpenCV (strtod) gives +-HUGE_VAL or 0.
    const std::size_t e = Lower(body).find('e');
    const bool tiny = e != std::string_view::npos && e + 1 < body.size() && body[e + 1] == '-';
    v = tiny ? 0.0 : std::numeric_limits<double>::infinity();
    if (body[0] == '-') v = -v;
  }
  n.kind = Kind::kReal;
  n.real = v;
  return n;
}

/// Applies a YAML tag or an XML/JSON type_id to `n`: the standard ones convert, others are kept.
void ApplyTag(StorageNode& n, const std::string& tag, const std::string& where_error_prefix,
              const std::string& path) {
  auto fail = [&](const std::string& what) {
    throw InputError(Where(path, n.line, where_error_prefix + what));
  };
  if (tag == "str") {
    n.kind = Kind::kString;
  } else if (tag == "int") {
    if (n.kind != Kind::kInt) fail("!!int on " + Snippet(n.text) + " (expected an integer)");
  } else if (tag == "float") {
    if (!n.IsNumber()) fail("!!float on " + Snippet(n.text) + " (expected a number)");
    n.kind = Kind::kReal;
  } else if (tag == "seq" || tag == "map") {
    if (n.kind != (tag == "seq" ? Kind::kSeq : Kind::kMap))
      fail("!!" + tag + " on a value that is not a " + (tag == "seq" ? "sequence" : "mapping"));
  } else {
    n.tag = tag;
  }
}

/// A key given twice in `map` is refused (a calibration with two camera_matrix entries is a
/// mistake, and which one OpenCV would use is not obvious). Linear: maps can be large.
void CheckDuplicateKeys(const StorageNode& map, const std::string& prefix,
                        const std::string& path) {
  std::unordered_map<std::string_view, int> first_line;
  first_line.reserve(map.children.size());
  for (const StorageNode& c : map.children) {
    const auto [it, inserted] = first_line.emplace(c.key, c.line);
    if (!inserted)
      throw InputError(Where(path, c.line,
                             prefix + "key " + Snippet(c.key) + " given twice (first at line " +
                                 std::to_string(it->second) + ")"));
  }
}

/// Common cursor over the text: position, line, column, and errors naming the line.
class Cursor {
 public:
  Cursor(std::string_view text, const std::string& path, const char* format)
      : t_(text), path_(path), prefix_(std::string("not an OpenCV ") + format + " file: ") {}

 protected:
  [[nodiscard]] char Peek(std::size_t k = 0) const {
    return pos_ + k < t_.size() ? t_[pos_ + k] : '\0';
  }
  [[nodiscard]] bool AtEnd() const { return pos_ >= t_.size(); }
  [[nodiscard]] int Column() const { return static_cast<int>(pos_ - line_start_); }
  [[nodiscard]] bool StartsWith(std::string_view s) const { return t_.substr(pos_, s.size()) == s; }
  [[nodiscard]] std::string_view Rest() const { return t_.substr(std::min(pos_, t_.size())); }
  void Advance() {
    if (pos_ < t_.size() && t_[pos_] == '\n') {
      ++line_;
      line_start_ = pos_ + 1;
    }
    ++pos_;
  }
  [[noreturn]] void Error(const std::string& what, int line = 0) const {
    throw InputError(Where(path_, line > 0 ? line : line_, prefix_ + what));
  }
  void CheckDepth(int depth) const {
    if (depth > kMaxStorageDepth)
      Error("collections nested deeper than " + std::to_string(kMaxStorageDepth) + " levels");
  }

  std::string_view t_;
  const std::string& path_;
  std::string prefix_;
  std::size_t pos_ = 0;
  std::size_t line_start_ = 0;
  int line_ = 1;
};

/// OpenCV's YAML: block mappings and sequences by indentation, flow collections, tags.
class YamlReader : public Cursor {
 public:
  YamlReader(std::string_view text, const std::string& path) : Cursor(text, path, "YAML") {}

  StorageNode Document() {
    while (SkipToContent() && Column() == 0 && Peek() == '%')
      Directive();
    if (AtEnd()) Error("no content (expected keys such as 'image_width: 640')");
    if (IsMarker("---")) {
      pos_ += 3;
      SkipSpaces();
      if (!AtLineEnd()) Error("content after '---' (expected it on the next line)");
      if (!SkipToContent()) Error("no content after '---'");
    }
    if (IsMarker("...")) Error("an empty document");
    StorageNode root = OwnLine(-1, 0);
    if (SkipToContent()) {
      if (IsMarker("...")) {
        pos_ += 3;
        SkipSpaces();
        if (!AtLineEnd() || SkipToContent()) Error("content after the end of the document ('...')");
      } else if (IsMarker("---")) {
        Error("a second document (expected one)");
      } else {
        Error("unexpected " + Snippet(Rest()) + " after the top-level collection");
      }
    }
    return root;
  }

 private:
  [[nodiscard]] bool AtLineEnd() const { return AtEnd() || Peek() == '\n'; }
  [[nodiscard]] bool IsMarker(std::string_view m) const {
    if (Column() != 0 || !StartsWith(m)) return false;
    const char c = Peek(3);
    return c == '\0' || c == ' ' || c == '\n' || c == '\r';
  }
  [[nodiscard]] bool IsDash() const {
    const char c = Peek(1);
    return Peek() == '-' && (c == '\0' || c == ' ' || c == '\n' || c == '\r');
  }

  /// Spaces, a trailing CR and a '#' comment on this line. YAML has no tabs.
  void SkipSpaces() {
    while (Peek() == ' ' || Peek() == '\r')
      ++pos_;
    if (Peek() == '\t') Error("a tab (YAML indents and separates with spaces)");
    if (Peek() == '#')
      while (!AtLineEnd())
        ++pos_;
  }
  /// To the next content, over blank and comment lines; false at the end of the text.
  bool SkipToContent() {
    for (;;) {
      SkipSpaces();
      if (AtEnd()) return false;
      if (Peek() != '\n') return true;
      Advance();
    }
  }

  void Directive() {
    const std::size_t end = std::min(t_.find('\n', pos_), t_.size());
    const std::string_view d = t_.substr(pos_, end - pos_);
    if (d.substr(0, 5) == "%YAML" && d.substr(0, 8) != "%YAML:1." && d.substr(0, 8) != "%YAML 1.")
      Error("unsupported version " + Snippet(d) + " (expected %YAML:1.0)");
    pos_ = end;
  }

  /// `!!name`, `!name` or `!<tag:yaml.org,2002:name>`.
  std::string Tag() {
    const int line = line_;
    ++pos_;
    std::string tag;
    if (Peek() == '<') {
      const std::size_t close = t_.find('>', pos_);
      const std::size_t nl = std::min(t_.find('\n', pos_), t_.size());
      if (close == std::string_view::npos || close > nl) Error("a '!<' tag without its '>'");
      std::string_view full = t_.substr(pos_ + 1, close - pos_ - 1);
      if (full.substr(0, 18) == "tag:yaml.org,2002:") full.remove_prefix(18);
      tag = std::string(full);
      pos_ = close + 1;
    } else {
      if (Peek() == '!') ++pos_;
      while (!AtLineEnd() && Peek() != ' ' && Peek() != '\r' && Peek() != ',' && Peek() != ']' &&
             Peek() != '}' && Peek() != '[' && Peek() != '{')
        tag.push_back(t_[pos_++]);
    }
    if (tag.empty()) Error("an empty tag", line);
    if (tag == "binary")
      Error("base64 data (!!binary) is not supported (write the file without FileStorage::BASE64)",
            line);
    return tag;
  }

  /// A value after `key:` (dash = false) or `- ` (dash = true) of the entry in column `owner`.
  StorageNode After(int owner, int depth, bool dash) {
    SkipSpaces();
    const int line = line_;
    std::string tag;
    if (Peek() == '!') {
      tag = Tag();
      SkipSpaces();
    }
    StorageNode n;
    if (AtLineEnd()) {
      if (!SkipToContent() || Column() <= owner || IsMarker("---") || IsMarker("..."))
        Error(dash ? "a '-' without a value" : "a key without a value", line);
      n = OwnLine(owner, depth);
    } else if (dash && (IsDash() || LineHasKey())) {
      n = OwnLine(owner, depth);  // compact forms: "- key: value", "- - item"
    } else {
      n = Inline(depth);
      EndOfLine();
    }
    if (!tag.empty()) ApplyTag(n, tag, prefix_, path_);
    return n;
  }

  void EndOfLine() {
    SkipSpaces();
    if (!AtLineEnd()) Error("unexpected " + Snippet(Rest()) + " after the value");
  }

  /// Whether the content from here to the end of the line is `key: ...` (OpenCV: a ':' ends a
  /// plain scalar outside flow collections, and makes a mapping).
  [[nodiscard]] bool LineHasKey() const {
    const char c = Peek();
    if (c == '[' || c == '{' || c == '"' || c == '\'' || c == '!') return false;
    for (std::size_t i = pos_; i < t_.size() && t_[i] != '\n'; ++i) {
      if (t_[i] == ':') return true;
      if (t_[i] == '#' && i > pos_ && t_[i - 1] == ' ') return false;
    }
    return false;
  }

  /// A value that starts a line, in a column right of `owner`.
  StorageNode OwnLine(int owner, int depth) {
    (void)owner;
    CheckDepth(depth + 1);
    if (IsDash()) return BlockSequence(depth + 1);
    if (LineHasKey()) return BlockMapping(depth + 1);
    if (Peek() == '!') Error("a tag on a line of its own (expected it after its key)");
    StorageNode n = Inline(depth);
    EndOfLine();
    return n;
  }

  /// After an entry of a block collection in `column`: whether another one follows (at the same
  /// column; a smaller column or a document marker ends the collection).
  bool NextEntry(int column, const char* what) {
    if (!SkipToContent() || Column() < column) return false;
    if (Column() > column)
      Error(std::string("unexpected indentation (expected the next ") + what + " in column " +
            std::to_string(column + 1) + ")");
    return !IsMarker("---") && !IsMarker("...");
  }

  StorageNode BlockMapping(int depth) {
    StorageNode map;
    map.kind = Kind::kMap;
    map.line = line_;
    const int column = Column();
    for (;;) {
      if (IsDash()) Error("a sequence item '- ' among the keys of a mapping");
      const int line = line_;
      if (!LineHasKey()) Error("expected 'key: value', got " + Snippet(Rest()));
      const std::size_t colon = t_.find(':', pos_);
      std::string_view key = t_.substr(pos_, colon - pos_);
      while (!key.empty() && (key.back() == ' ' || key.back() == '\r'))
        key.remove_suffix(1);
      if (key.empty()) Error("an empty key");
      if (key[0] == '-') Error("a key may not start with '-': " + Snippet(key));
      if (key[0] == '&' || key[0] == '*') Error("anchors and aliases are not supported");
      if (key[0] == '?') Error("complex keys ('?') are not supported");
      pos_ = colon + 1;
      StorageNode value = After(column, depth, false);
      value.key = std::string(key);
      value.line = line;
      map.children.push_back(std::move(value));
      if (!NextEntry(column, "key")) break;
    }
    CheckDuplicateKeys(map, prefix_, path_);
    return map;
  }

  StorageNode BlockSequence(int depth) {
    StorageNode seq;
    seq.kind = Kind::kSeq;
    seq.line = line_;
    const int column = Column();
    for (;;) {
      if (!IsDash())
        Error("expected a sequence item '- ' in column " + std::to_string(column + 1) + ", got " +
              Snippet(Rest()));
      ++pos_;
      seq.children.push_back(After(column, depth, true));
      if (!NextEntry(column, "'- '")) break;
    }
    return seq;
  }

  /// A value within one line: a flow collection, a quoted or a plain scalar.
  StorageNode Inline(int depth) {
    const char c = Peek();
    if (c == '[' || c == '{') return Flow(depth + 1);
    if (c == '"' || c == '\'') return Quoted();
    if (c == '&' || c == '*') Error("anchors and aliases are not supported");
    if (c == '|' || c == '>') Error("multi-line text ('|', '>') is not supported");
    if (c == '!') Error("a second tag");
    return Plain(false);
  }

  /// Spaces, comments and line breaks inside a flow collection.
  void SkipFlowSpace() {
    for (;;) {
      SkipSpaces();
      if (Peek() != '\n') return;
      Advance();
    }
  }

  StorageNode Flow(int depth) {
    CheckDepth(depth);
    const int line = line_;
    const char open = Peek(), close = open == '[' ? ']' : '}';
    StorageNode n;
    n.kind = open == '[' ? Kind::kSeq : Kind::kMap;
    n.line = line;
    ++pos_;
    for (bool first = true;; first = false) {
      SkipFlowSpace();
      if (AtEnd())
        Error(std::string("'") + open + "' without its '" + close + "' (opened on line " +
              std::to_string(line) + ")");
      if (Peek() == close) {
        ++pos_;
        break;
      }
      if (Peek() == ']' || Peek() == '}')
        Error(std::string("'") + Peek() + "' closes a '" + open + "' (opened on line " +
              std::to_string(line) + ")");
      if (!first) {
        if (Peek() != ',')
          Error(std::string("expected ',' or '") + close + "', got " + Snippet(Rest()));
        ++pos_;
        SkipFlowSpace();
        if (Peek() == close) {  // a trailing comma, as OpenCV allows
          ++pos_;
          break;
        }
      }
      if (n.kind == Kind::kMap) {
        const int key_line = line_;
        std::size_t end = pos_;
        while (end < t_.size() && t_[end] != ':' && t_[end] != ',' && t_[end] != '}' &&
               t_[end] != ']' && t_[end] != '\n')
          ++end;
        if (end >= t_.size() || t_[end] != ':')
          Error("expected 'key: value' in '{ }', got " + Snippet(Rest()));
        std::string_view key = t_.substr(pos_, end - pos_);
        while (!key.empty() && (key.back() == ' ' || key.back() == '\r'))
          key.remove_suffix(1);
        if (key.empty()) Error("an empty key");
        pos_ = end + 1;
        SkipFlowSpace();
        StorageNode value = FlowItem(depth);
        value.key = std::string(key);
        value.line = key_line;
        n.children.push_back(std::move(value));
      } else {
        n.children.push_back(FlowItem(depth));
      }
    }
    if (n.kind == Kind::kMap) CheckDuplicateKeys(n, prefix_, path_);
    return n;
  }

  StorageNode FlowItem(int depth) {
    std::string tag;
    if (Peek() == '!') {
      tag = Tag();
      SkipFlowSpace();
    }
    StorageNode n;
    const char c = Peek();
    if (c == '[' || c == '{') {
      n = Flow(depth + 1);
    } else if (c == '"' || c == '\'') {
      n = Quoted();
    } else if (c == '&' || c == '*') {
      Error("anchors and aliases are not supported");
    } else {
      n = Plain(true);
    }
    if (!tag.empty()) ApplyTag(n, tag, prefix_, path_);
    return n;
  }

  StorageNode Quoted() {
    const int line = line_;
    const char q = Peek();
    ++pos_;
    std::string s;
    for (;;) {
      if (AtLineEnd() || Peek() == '\r')
        Error("a string without its closing quote (a string ends on its line)", line);
      const char c = t_[pos_++];
      if (c == q) {
        if (q == '\'' && Peek() == '\'') {
          s.push_back('\'');
          ++pos_;
          continue;
        }
        break;
      }
      if (q == '"' && c == '\\') {
        const char e = Peek();
        ++pos_;
        switch (e) {
          case 'n':
            s.push_back('\n');
            break;
          case 't':
            s.push_back('\t');
            break;
          case 'r':
            s.push_back('\r');
            break;
          case '"':
          case '\\':
          case '\'':
          case '/':
            s.push_back(e);
            break;
          default:
            Error(std::string("an escape '\\") + EscapeControl(std::string_view(&e, 1)) +
                      "' in a string (expected \\n, \\t, \\r, \\\", \\\\ or \\')",
                  line);
        }
        continue;
      }
      s.push_back(c);
    }
    StorageNode n;
    n.kind = Kind::kString;
    n.line = line;
    n.text = std::move(s);
    return n;
  }

  /// A plain scalar: to the end of the line (or a ' #' comment); in a flow collection also to
  /// the next ',', ']' or '}'.
  StorageNode Plain(bool flow) {
    const int line = line_;
    const std::size_t start = pos_;
    while (!AtLineEnd() && Peek() != '\r' &&
           !(flow && (Peek() == ',' || Peek() == ']' || Peek() == '}')) &&
           !(Peek() == '#' && pos_ > start && t_[pos_ - 1] == ' ')) {
      if (Peek() == '\t') Error("a tab (YAML indents and separates with spaces)");
      ++pos_;
    }
    std::string_view text = t_.substr(start, pos_ - start);
    while (!text.empty() && text.back() == ' ')
      text.remove_suffix(1);
    if (text.empty()) Error("a value is missing");
    return Scalar(text, line, path_, prefix_);
  }
};

/// OpenCV's XML: <opencv_storage> holding elements; type_id attributes; <_> sequence items;
/// whitespace-separated values, strings in double quotes.
class XmlReader : public Cursor {
 public:
  XmlReader(std::string_view text, const std::string& path) : Cursor(text, path, "XML") {}

  StorageNode Document() {
    SkipMisc();
    if (Peek() != '<') Error("expected '<opencv_storage>', got " + Snippet(Rest()));
    StorageNode root = Element(1);
    if (root.key != "opencv_storage")
      Error("the root element is <" + EscapeControl(root.key) + "> (expected <opencv_storage>)",
            root.line);
    SkipMisc();
    if (!AtEnd()) Error("content after </opencv_storage>: " + Snippet(Rest()));
    if (root.kind == Kind::kString && root.text.empty()) root.kind = Kind::kMap;  // no entries
    if (root.kind != Kind::kMap) Error("<opencv_storage> does not hold named elements", root.line);
    root.key.clear();
    return root;
  }

 private:
  void SkipWhite() {
    while (Peek() == ' ' || Peek() == '\t' || Peek() == '\r' || Peek() == '\n')
      Advance();
  }
  void SkipComment() {
    const int line = line_;
    const std::size_t end = t_.find("-->", pos_ + 4);
    if (end == std::string_view::npos) Error("a comment '<!--' without its '-->'", line);
    while (pos_ < end + 3)
      Advance();
  }
  /// Whitespace, comments and <?...?> processing instructions between elements.
  void SkipMisc() {
    for (;;) {
      SkipWhite();
      if (StartsWith("<!--")) {
        SkipComment();
      } else if (StartsWith("<?")) {
        const int line = line_;
        const std::size_t end = t_.find("?>", pos_ + 2);
        if (end == std::string_view::npos) Error("a '<?' without its '?>'", line);
        while (pos_ < end + 2)
          Advance();
      } else if (StartsWith("<!")) {
        Error("a DTD or '<!' declaration is not supported");
      } else {
        return;
      }
    }
  }

  static bool IsNameChar(char c) {
    return IsAlnum(c) || c == '_' || c == '-' || c == '.' || c == ':' ||
           static_cast<unsigned char>(c) >= 0x80;
  }

  std::string Name() {
    std::string name;
    while (IsNameChar(Peek()))
      name.push_back(t_[pos_++]);
    if (name.empty()) Error("expected an element name, got " + Snippet(Rest()));
    return name;
  }

  /// Text with the five entities and &#N; / &#xN; replaced.
  void Entity(std::string& out) {
    const std::size_t semi = t_.find(';', pos_);
    if (semi == std::string_view::npos || semi - pos_ > 10)
      Error("a '&' that is not an entity (expected &lt; &gt; &amp; &quot; &apos;)");
    const std::string_view e = t_.substr(pos_ + 1, semi - pos_ - 1);
    if (e == "lt")
      out.push_back('<');
    else if (e == "gt")
      out.push_back('>');
    else if (e == "amp")
      out.push_back('&');
    else if (e == "quot")
      out.push_back('"');
    else if (e == "apos")
      out.push_back('\'');
    else if (e.size() > 1 && e[0] == '#') {
      const bool hex = e[1] == 'x' || e[1] == 'X';
      const std::string_view digits = e.substr(hex ? 2 : 1);
      unsigned v = 0;
      const auto [end, ec] =
          std::from_chars(digits.data(), digits.data() + digits.size(), v, hex ? 16 : 10);
      if (ec != std::errc() || end != digits.data() + digits.size() || v == 0 || v > 0x7F)
        Error("a character reference '&" + EscapeControl(e) + ";' (expected ASCII text)");
      out.push_back(static_cast<char>(v));
    } else {
      Error("an entity '&" + EscapeControl(e) + ";' (expected &lt; &gt; &amp; &quot; &apos;)");
    }
    pos_ = semi + 1;
  }

  StorageNode Element(int depth) {
    CheckDepth(depth);
    const int line = line_;
    ++pos_;  // '<'
    StorageNode n;
    n.line = line;
    n.key = Name();
    std::string type_id;
    bool empty = false;
    for (;;) {
      SkipWhite();
      if (StartsWith("/>")) {
        pos_ += 2;
        empty = true;
        break;
      }
      if (Peek() == '>') {
        ++pos_;
        break;
      }
      if (AtEnd()) Error("<" + EscapeControl(n.key) + " without its '>'", line);
      const std::string attr = Name();
      SkipWhite();
      if (Peek() != '=') Error("attribute " + Snippet(attr) + " without '=\"value\"'");
      ++pos_;
      SkipWhite();
      const char q = Peek();
      if (q != '"' && q != '\'') Error("attribute " + Snippet(attr) + ": expected a quoted value");
      ++pos_;
      std::string value;
      while (!AtEnd() && Peek() != q) {
        if (Peek() == '&') {
          Entity(value);
        } else {
          value.push_back(Peek());
          Advance();
        }
      }
      if (AtEnd()) Error("attribute " + Snippet(attr) + ": a value without its closing quote");
      ++pos_;
      if (attr == "type_id") type_id = value;
    }
    std::vector<StorageNode> elements;
    std::string text;
    bool text_is_blank = true;
    while (!empty) {
      if (AtEnd())
        Error("<" + EscapeControl(n.key) + "> without its </" + EscapeControl(n.key) + ">", line);
      if (StartsWith("<!--")) {
        SkipComment();
      } else if (StartsWith("</")) {
        pos_ += 2;
        const std::string close = Name();
        if (close != n.key)
          Error("</" + EscapeControl(close) + "> closes <" + EscapeControl(n.key) +
                "> (opened on line " + std::to_string(line) + ")");
        SkipWhite();
        if (Peek() != '>') Error("</" + EscapeControl(close) + " without its '>'");
        ++pos_;
        break;
      } else if (StartsWith("<!") || StartsWith("<?")) {
        Error("a '<!' or '<?' inside an element");
      } else if (Peek() == '<') {
        elements.push_back(Element(depth + 1));
      } else if (Peek() == '&') {
        Entity(text);
        text_is_blank = false;
      } else {
        const char c = Peek();
        if (c != ' ' && c != '\t' && c != '\r' && c != '\n') text_is_blank = false;
        text.push_back(c);
        Advance();
      }
    }
    if (!elements.empty()) {
      if (!text_is_blank)
        Error("<" + EscapeControl(n.key) + "> holds both text and elements", line);
      const bool items = elements.front().key == "_";
      for (const StorageNode& e : elements)
        if ((e.key == "_") != items)
          Error("<" + EscapeControl(n.key) + "> mixes <_> items and named elements", e.line);
      n.kind = items ? Kind::kSeq : Kind::kMap;
      n.children = std::move(elements);
      if (items)
        for (StorageNode& e : n.children)
          e.key.clear();
      else
        CheckDuplicateKeys(n, prefix_, path_);
    } else {
      Values(text, line, n);
    }
    if (!type_id.empty()) {
      if (n.kind == Kind::kString && n.text.empty()) n.kind = Kind::kMap;
      ApplyTag(n, type_id, prefix_, path_);
    }
    return n;
  }

  /// The text of an element without child elements: one value is a scalar, several a sequence.
  void Values(const std::string& text, int line, StorageNode& n) {
    std::vector<StorageNode> values;
    std::size_t i = 0;
    while (i < text.size()) {
      const char c = text[i];
      if (c == ' ' || c == '\t' || c == '\r' || c == '\n') {
        ++i;
        continue;
      }
      if (c == '"') {
        const std::size_t end = text.find('"', i + 1);
        if (end == std::string::npos) Error("a string without its closing '\"'", line);
        StorageNode s;
        s.kind = Kind::kString;
        s.line = line;
        s.text = text.substr(i + 1, end - i - 1);
        values.push_back(std::move(s));
        i = end + 1;
        continue;
      }
      std::size_t end = i;
      while (end < text.size() && text[end] != ' ' && text[end] != '\t' && text[end] != '\r' &&
             text[end] != '\n' && text[end] != '"')
        ++end;
      values.push_back(Scalar(std::string_view(text).substr(i, end - i), line, path_, prefix_));
      i = end;
    }
    const std::string key = std::move(n.key);
    if (values.size() == 1) {
      n = std::move(values.front());
    } else if (values.empty()) {
      n.kind = Kind::kString;
      n.text.clear();
    } else {
      n.kind = Kind::kSeq;
      n.children = std::move(values);
    }
    n.key = key;
    n.line = line;
  }
};

/// JSON, as OpenCV writes it (`"type_id": "opencv-matrix"` inside the matrix's object).
StorageNode FromJson(const nlohmann::json& j, const std::string& path) {
  StorageNode n;
  switch (j.type()) {
    case nlohmann::json::value_t::object: {
      n.kind = Kind::kMap;
      std::string type_id;
      for (const auto& [key, value] : j.items()) {
        if (key == "type_id" && value.is_string()) {
          type_id = value.get<std::string>();
          continue;
        }
        StorageNode c = FromJson(value, path);
        c.key = key;
        n.children.push_back(std::move(c));
      }
      if (!type_id.empty()) ApplyTag(n, type_id, "not an OpenCV JSON file: ", path);
      break;
    }
    case nlohmann::json::value_t::array:
      n.kind = Kind::kSeq;
      for (const auto& value : j)
        n.children.push_back(FromJson(value, path));
      break;
    case nlohmann::json::value_t::number_integer:
      n.kind = Kind::kInt;
      n.integer = j.get<std::int64_t>();
      n.real = static_cast<double>(n.integer);
      n.text = std::to_string(n.integer);
      break;
    case nlohmann::json::value_t::number_unsigned:
      if (j.get<std::uint64_t>() >
          static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
        n.kind = Kind::kReal;
        n.real = static_cast<double>(j.get<std::uint64_t>());
      } else {
        n.kind = Kind::kInt;
        n.integer = static_cast<std::int64_t>(j.get<std::uint64_t>());
        n.real = static_cast<double>(n.integer);
      }
      n.text = j.dump();
      break;
    case nlohmann::json::value_t::number_float:
      n.kind = Kind::kReal;
      n.real = j.get<double>();
      n.text = j.dump();
      break;
    case nlohmann::json::value_t::string:
      n.kind = Kind::kString;
      n.text = j.get<std::string>();
      break;
    default:  // true, false, null
      n.kind = Kind::kString;
      n.text = j.dump();
      break;
  }
  return n;
}

StorageNode ReadJson(std::string_view text, const std::string& path) {
  const std::string prefix = "not an OpenCV JSON file: ";
  // The nesting is checked before nlohmann::json builds (and later frees) the tree.
  int depth = 0, line = 1;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') ++line;
    if (in_string) {
      if (c == '\\')
        ++i;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxStorageDepth)
        throw InputError(Where(path, line,
                               prefix + "collections nested deeper than " +
                                   std::to_string(kMaxStorageDepth) + " levels"));
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end(), nullptr, true, /*ignore_comments=*/true);
  } catch (const nlohmann::json::parse_error& e) {
    const std::size_t at = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    const int where = 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
    throw InputError(Where(path, where, prefix + "a syntax error (expected JSON)"));
  } catch (const nlohmann::json::exception&) {
    // out_of_range 406: a number beyond a double (found by tests/fuzz/calibration_fuzz.cpp)
    throw InputError(Where(path, 0, prefix + "a number out of range (expected JSON numbers)"));
  }
  if (!j.is_object()) throw InputError(Where(path, 1, prefix + "the top level is not an object"));
  return FromJson(j, path);
}

std::string_view AfterBomAndSpace(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  while (!text.empty() && (text[0] == ' ' || text[0] == '\t' || text[0] == '\r' || text[0] == '\n'))
    text.remove_prefix(1);
  return text;
}

}  // namespace

const char* StorageFormat(std::string_view text) {
  const std::string_view t = AfterBomAndSpace(text);
  if (!t.empty() && t[0] == '<') return "XML";
  if (!t.empty() && t[0] == '{') return "JSON";
  return "YAML";
}

StorageNode ReadStorage(std::string_view text, const std::string& path) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  const std::string_view format = StorageFormat(text);
  if (format == "XML") return XmlReader(text, path).Document();
  if (format == "JSON") return ReadJson(text, path);
  return YamlReader(text, path).Document();
}

}  // namespace tribors::tools
