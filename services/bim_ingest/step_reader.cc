#include "services/bim_ingest/step_reader.h"

#include <iconv.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cstring>
#include <mutex>
#include <unordered_map>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"

namespace sitenav::bim {
namespace {

// Nesting deeper than this is refused rather than recursed into (hostile input).
constexpr int kMaxDepth = 64;

bool IsKeywordStart(char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; }
bool IsKeywordChar(char c) { return IsKeywordStart(c) || (c >= '0' && c <= '9') || c == '-'; }
bool IsDigit(char c) { return c >= '0' && c <= '9'; }
bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

std::string Upper(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  }
  return out;
}

std::string Describe(const char* p, const char* end) {
  if (p >= end) return "end of file";
  char c = *p;
  if (c == '\n' || c == '\r') return "end of line";
  if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) {
    return absl::StrCat("byte 0x", absl::Hex(static_cast<unsigned char>(c)));
  }
  return absl::StrCat("'", std::string(1, c), "'");
}

// Characters that matter while skipping over an argument list.
struct SkipTable {
  std::array<bool, 256> special{};
  SkipTable() {
    for (char c : {'(', ')', '\'', '"', '/', '\n'}) special[static_cast<unsigned char>(c)] = true;
  }
};
const SkipTable kSkip;

// Length of the well-formed UTF-8 sequence starting at `p` (a byte >= 0x80), or 0 when it is not one
// (Unicode 15, table 3-7: no overlongs, no surrogates, nothing above U+10FFFF).
int Utf8SequenceLength(const char* p, const char* end) {
  const auto byte = [&](int i) { return p + i < end ? static_cast<unsigned char>(p[i]) : 0u; };
  const unsigned b0 = byte(0);
  const auto continuation = [&](int i, unsigned low = 0x80, unsigned high = 0xBF) {
    return byte(i) >= low && byte(i) <= high;
  };
  if (b0 >= 0xC2 && b0 <= 0xDF) return continuation(1) ? 2 : 0;
  if (b0 == 0xE0) return continuation(1, 0xA0) && continuation(2) ? 3 : 0;
  if ((b0 >= 0xE1 && b0 <= 0xEC) || b0 == 0xEE || b0 == 0xEF) return continuation(1) && continuation(2) ? 3 : 0;
  if (b0 == 0xED) return continuation(1, 0x80, 0x9F) && continuation(2) ? 3 : 0;
  if (b0 == 0xF0) return continuation(1, 0x90) && continuation(2) && continuation(3) ? 4 : 0;
  if (b0 >= 0xF1 && b0 <= 0xF3) return continuation(1) && continuation(2) && continuation(3) ? 4 : 0;
  if (b0 == 0xF4) return continuation(1, 0x80, 0x8F) && continuation(2) && continuation(3) ? 4 : 0;
  return 0;
}

void AppendUtf8(uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else {
    out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  }
}

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// Reads `n` hex digits at p; -1 if any is not hex.
int64_t ReadHex(const char* p, int n) {
  int64_t v = 0;
  for (int i = 0; i < n; ++i) {
    int d = HexDigit(p[i]);
    if (d < 0) return -1;
    v = v * 16 + d;
  }
  return v;
}

// The upper half (0x80..0xFF) of ISO 8859-<part> as a Unicode code point, through glibc's iconv.
uint32_t Iso8859ToUnicode(int part, unsigned char byte) {
  if (part == 1 || byte < 0xA0) return byte;  // 8859-1 and the C1 range map one to one
  static std::mutex mutex;
  static std::unordered_map<int, std::array<uint32_t, 96>> tables;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = tables.find(part);
  if (it == tables.end()) {
    std::array<uint32_t, 96> table{};
    iconv_t cd = iconv_open("UTF-32LE", absl::StrCat("ISO-8859-", part).c_str());
    for (int i = 0; i < 96; ++i) {
      table[i] = 0xFFFD;
      if (cd == reinterpret_cast<iconv_t>(-1)) continue;
      char in = static_cast<char>(0xA0 + i);
      char out[4];
      char* in_p = &in;
      char* out_p = out;
      size_t in_left = 1;
      size_t out_left = 4;
      if (iconv(cd, &in_p, &in_left, &out_p, &out_left) != static_cast<size_t>(-1) && out_left == 0) {
        table[i] = static_cast<uint32_t>(static_cast<unsigned char>(out[0])) |
                   static_cast<uint32_t>(static_cast<unsigned char>(out[1])) << 8 |
                   static_cast<uint32_t>(static_cast<unsigned char>(out[2])) << 16 |
                   static_cast<uint32_t>(static_cast<unsigned char>(out[3])) << 24;
      }
    }
    if (cd != reinterpret_cast<iconv_t>(-1)) iconv_close(cd);
    it = tables.emplace(part, table).first;
  }
  return it->second[byte - 0xA0];
}

}  // namespace

absl::StatusOr<std::string> DecodeStepString(std::string_view raw) {
  std::string out;
  out.reserve(raw.size());
  int code_page = 1;  // \PA\ = ISO 8859-1 until a \P?\ directive says otherwise
  const char* p = raw.data();
  const char* end = p + raw.size();
  auto error = [&](const char* at, const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat("string escape at character ", at - raw.data() + 1, ": ", what));
  };
  while (p < end) {
    char c = *p;
    if (c == '\'') {
      // '' is one apostrophe; a lone one cannot appear inside a well-formed string body.
      out.push_back('\'');
      p += (p + 1 < end && p[1] == '\'') ? 2 : 1;
      continue;
    }
    if (c != '\\') {
      const int length = static_cast<unsigned char>(c) < 0x80 ? 1 : Utf8SequenceLength(p, end);
      if (length > 0) {
        out.append(p, length);
        p += length;
      } else {
        // Raw 8-bit bytes that are not UTF-8 (some exporters write Latin-1 unescaped): read as ISO 8859-1,
        // so every decoded string is valid UTF-8.
        AppendUtf8(static_cast<unsigned char>(c), &out);
        ++p;
      }
      continue;
    }
    if (p + 1 >= end) return error(p, "lone '\\' at the end");
    char d = p[1];
    if (d == '\\') {
      out.push_back('\\');
      p += 2;
    } else if (d == 'S' && p + 2 < end && p[2] == '\\') {
      // \S\c: the character c + 128 of the current ISO 8859 page.
      if (p + 3 >= end) return error(p, "\\S\\ without a character");
      unsigned char byte = static_cast<unsigned char>(p[3]) | 0x80;
      AppendUtf8(Iso8859ToUnicode(code_page, byte), &out);
      p += 4;
    } else if (d == 'P' && p + 3 < end && p[3] == '\\' && p[2] >= 'A' && p[2] <= 'I') {
      code_page = p[2] - 'A' + 1;
      p += 4;
    } else if (d == 'X' && p + 2 < end && p[2] == '\\') {
      // \X\hh: one 8-bit code of ISO 8859-1.
      int64_t v = p + 5 <= end ? ReadHex(p + 3, 2) : -1;
      if (v < 0) return error(p, "\\X\\ needs two hex digits");
      AppendUtf8(static_cast<uint32_t>(v), &out);
      p += 5;
    } else if (d == 'X' && p + 3 < end && (p[2] == '2' || p[2] == '4') && p[3] == '\\') {
      // \X2\hhhh...\X0\ (UTF-16) or \X4\hhhhhhhh...\X0\ (UTF-32).
      const int width = p[2] == '2' ? 4 : 8;
      const char* q = p + 4;
      uint32_t high_surrogate = 0;
      while (true) {
        if (q + 4 <= end && std::memcmp(q, "\\X0\\", 4) == 0) {
          q += 4;
          break;
        }
        if (q + width > end) return error(p, "\\X2\\ or \\X4\\ not closed by \\X0\\");
        int64_t v = ReadHex(q, width);
        if (v < 0) return error(q, "expected hex digits before \\X0\\");
        q += width;
        uint32_t cp = static_cast<uint32_t>(v);
        if (width == 4 && cp >= 0xD800 && cp <= 0xDBFF) {
          high_surrogate = cp;
          continue;
        }
        if (width == 4 && cp >= 0xDC00 && cp <= 0xDFFF) {
          if (high_surrogate == 0) return error(q - width, "low surrogate without a high one");
          cp = 0x10000 + ((high_surrogate - 0xD800) << 10) + (cp - 0xDC00);
          high_surrogate = 0;
        } else if (high_surrogate != 0) {
          return error(q - width, "high surrogate without a low one");
        }
        if (cp > 0x10FFFF) return error(q - width, "code point above U+10FFFF");
        if (cp >= 0xD800 && cp <= 0xDFFF) return error(q - width, "surrogate code point in \\X4\\");
        AppendUtf8(cp, &out);
      }
      if (high_surrogate != 0) return error(q, "high surrogate at the end of \\X2\\");
      p = q;
    } else if (d == 'N' && p + 2 < end && p[2] == '\\') {
      out.push_back('\n');  // \N\: new line (Part 21 edition 3)
      p += 3;
    } else {
      return error(p, absl::StrCat("unknown escape '\\", std::string(1, d), "'"));
    }
  }
  return out;
}

bool StepValue::AsNumber(double* out) const {
  if (kind == Kind::kReal) {
    *out = real;
    return true;
  }
  if (kind == Kind::kInteger) {
    *out = static_cast<double>(integer);
    return true;
  }
  return false;
}

struct StepFile::Impl {
  std::string bytes;
  std::vector<std::string> schemas;
  std::string authoring_application;
  std::vector<StepRecord> records;
  std::vector<std::string> type_names;
  std::vector<std::vector<const StepRecord*>> by_type;
  absl::flat_hash_map<std::string, uint32_t> type_index;
  // id -> index + 1 in `records` when ids are dense enough; else the map.
  std::vector<uint32_t> dense_ids;
  absl::flat_hash_map<uint64_t, uint32_t> sparse_ids;
  // Offsets of '\n', built the first time a line number is asked for.
  mutable std::once_flag lines_once;
  mutable std::vector<uint32_t> newlines;

  int LineOf(uint32_t offset) const {
    std::call_once(lines_once, [this] {
      const char* base = bytes.data();
      const char* p = base;
      const char* end = base + bytes.size();
      while ((p = static_cast<const char*>(std::memchr(p, '\n', end - p))) != nullptr) {
        newlines.push_back(static_cast<uint32_t>(p - base));
        ++p;
      }
    });
    return static_cast<int>(std::lower_bound(newlines.begin(), newlines.end(), offset) - newlines.begin()) + 1;
  }

  int ColumnOf(uint32_t offset) const {
    int line = LineOf(offset);
    uint32_t start = line >= 2 ? newlines[line - 2] + 1 : 0;
    return static_cast<int>(offset - start) + 1;
  }

  absl::Status ErrorAt(const char* at, const std::string& what) const {
    uint32_t offset = static_cast<uint32_t>(std::min<size_t>(at - bytes.data(), bytes.size()));
    return absl::InvalidArgumentError(
        absl::StrCat("line ", LineOf(offset), ", column ", ColumnOf(offset), ": ", what));
  }
};

namespace {

// Parses values out of [p, end) of one record; recursive over nested lists.
class ValueParser {
 public:
  ValueParser(const StepFile::Impl& file, const char* p, const char* end) : file_(file), p_(p), end_(end) {}

  // The argument list at p: '(' values ')'.
  absl::Status ParseList(std::vector<StepValue>* out, int depth) {
    if (depth > kMaxDepth) return Error(absl::StrCat("lists nested deeper than ", kMaxDepth));
    SkipSpace();
    if (p_ >= end_ || *p_ != '(') return Error(absl::StrCat("expected '(' , found ", Describe(p_, end_)));
    ++p_;
    SkipSpace();
    if (p_ < end_ && *p_ == ')') {
      ++p_;
      return absl::OkStatus();
    }
    while (true) {
      out->emplace_back();
      absl::Status status = ParseValue(&out->back(), depth);
      if (!status.ok()) return status;
      SkipSpace();
      if (p_ < end_ && *p_ == ',') {
        ++p_;
        continue;
      }
      if (p_ < end_ && *p_ == ')') {
        ++p_;
        return absl::OkStatus();
      }
      return Error(absl::StrCat("expected ',' or ')' after a value, found ", Describe(p_, end_)));
    }
  }

  // Parts of a complex instance: '(' TYPE(args) TYPE(args) ... ')'.
  absl::Status ParseParts(std::vector<StepPart>* out) {
    SkipSpace();
    if (p_ >= end_ || *p_ != '(') return Error("expected '(' starting a complex instance");
    ++p_;
    while (true) {
      SkipSpace();
      if (p_ < end_ && *p_ == ')') {
        ++p_;
        if (out->empty()) return Error("empty complex instance");
        return absl::OkStatus();
      }
      if (p_ >= end_ || !IsKeywordStart(*p_)) {
        return Error(absl::StrCat("expected a type name in a complex instance, found ", Describe(p_, end_)));
      }
      const char* start = p_;
      while (p_ < end_ && IsKeywordChar(*p_)) ++p_;
      out->push_back({Upper(std::string_view(start, p_ - start)), {}});
      absl::Status status = ParseList(&out->back().arguments, 1);
      if (!status.ok()) return status;
    }
  }

  const char* position() const { return p_; }

  void SkipSpace() {
    while (p_ < end_) {
      if (IsSpace(*p_)) {
        ++p_;
      } else if (*p_ == '/' && p_ + 1 < end_ && p_[1] == '*') {
        const char* close = Find("*/", p_ + 2);
        p_ = close == nullptr ? end_ : close + 2;
      } else {
        break;
      }
    }
  }

 private:
  const char* Find(const char* needle, const char* from) const {
    std::string_view hay(from, end_ - from);
    size_t at = hay.find(needle);
    return at == std::string_view::npos ? nullptr : from + at;
  }

  absl::Status Error(const std::string& what) const { return file_.ErrorAt(p_, what); }

  absl::Status ParseValue(StepValue* value, int depth) {
    SkipSpace();
    if (p_ >= end_) return Error("expected a value, found the end of the record");
    const char c = *p_;
    switch (c) {
      case '$':
        value->kind = StepValue::Kind::kNull;
        ++p_;
        return absl::OkStatus();
      case '*':
        value->kind = StepValue::Kind::kDerived;
        ++p_;
        return absl::OkStatus();
      case '#': {
        ++p_;
        const char* start = p_;
        uint64_t id = 0;
        auto [next, ec] = std::from_chars(p_, end_, id);
        if (ec != std::errc() || next == start) return Error("expected digits after '#'");
        p_ = next;
        value->kind = StepValue::Kind::kReference;
        value->reference = id;
        return absl::OkStatus();
      }
      case '\'':
        return ParseString(value);
      case '"': {
        const char* close = static_cast<const char*>(std::memchr(p_ + 1, '"', end_ - p_ - 1));
        if (close == nullptr) return Error("binary value not closed by '\"'");
        value->kind = StepValue::Kind::kBinary;
        value->text.assign(p_ + 1, close - p_ - 1);
        for (char h : value->text) {
          if (HexDigit(h) < 0) return Error("binary value holds a character that is not a hex digit");
        }
        p_ = close + 1;
        return absl::OkStatus();
      }
      case '.': {
        const char* start = ++p_;
        while (p_ < end_ && (IsKeywordChar(*p_))) ++p_;
        if (p_ >= end_ || *p_ != '.' || p_ == start) return Error("expected an enumeration like .NAME.");
        value->kind = StepValue::Kind::kEnum;
        value->text = Upper(std::string_view(start, p_ - start));
        ++p_;
        return absl::OkStatus();
      }
      case '(':
        value->kind = StepValue::Kind::kList;
        return ParseList(&value->items, depth + 1);
      default:
        break;
    }
    if (IsDigit(c) || c == '-' || c == '+') return ParseNumber(value);
    if (IsKeywordStart(c)) {
      const char* start = p_;
      while (p_ < end_ && IsKeywordChar(*p_)) ++p_;
      value->kind = StepValue::Kind::kTyped;
      value->text = Upper(std::string_view(start, p_ - start));
      return ParseList(&value->items, depth + 1);
    }
    return Error(absl::StrCat("expected a value, found ", Describe(p_, end_)));
  }

  absl::Status ParseNumber(StepValue* value) {
    const char* start = p_;
    if (*p_ == '+' || *p_ == '-') ++p_;
    const char* digits = p_;
    while (p_ < end_ && IsDigit(*p_)) ++p_;
    if (p_ == digits) return file_.ErrorAt(start, "expected digits in a number");
    bool real = false;
    if (p_ < end_ && *p_ == '.') {
      real = true;
      ++p_;
      while (p_ < end_ && IsDigit(*p_)) ++p_;
    }
    if (p_ < end_ && (*p_ == 'E' || *p_ == 'e')) {
      real = true;
      ++p_;
      if (p_ < end_ && (*p_ == '+' || *p_ == '-')) ++p_;
      const char* exponent = p_;
      while (p_ < end_ && IsDigit(*p_)) ++p_;
      if (p_ == exponent) return file_.ErrorAt(start, "expected digits in the exponent of a number");
    }
    // std::from_chars reads the C locale's format regardless of the process locale; it takes no '+'.
    const char* first = *start == '+' ? start + 1 : start;
    if (real) {
      double v = 0;
      auto [next, ec] = std::from_chars(first, p_, v);
      if (ec == std::errc::result_out_of_range) return file_.ErrorAt(start, "real number out of range");
      if (ec != std::errc() || next != p_) return file_.ErrorAt(start, "malformed real number");
      value->kind = StepValue::Kind::kReal;
      value->real = v;
    } else {
      int64_t v = 0;
      auto [next, ec] = std::from_chars(first, p_, v);
      if (ec == std::errc::result_out_of_range) return file_.ErrorAt(start, "integer out of the 64-bit range");
      if (ec != std::errc() || next != p_) return file_.ErrorAt(start, "malformed integer");
      value->kind = StepValue::Kind::kInteger;
      value->integer = v;
    }
    return absl::OkStatus();
  }

  absl::Status ParseString(StepValue* value) {
    const char* open = p_;
    const char* q = p_ + 1;
    while (true) {
      const char* quote = static_cast<const char*>(std::memchr(q, '\'', end_ - q));
      if (quote == nullptr) return file_.ErrorAt(open, "string not closed by \"'\"");
      if (quote + 1 < end_ && quote[1] == '\'') {
        q = quote + 2;
        continue;
      }
      auto decoded = DecodeStepString(std::string_view(open + 1, quote - open - 1));
      if (!decoded.ok()) return file_.ErrorAt(open, std::string(decoded.status().message()));
      value->kind = StepValue::Kind::kString;
      value->text = std::move(*decoded);
      p_ = quote + 1;
      return absl::OkStatus();
    }
  }

  const StepFile::Impl& file_;
  const char* p_;
  const char* end_;
};

// The first pass: sections, records and their extents, no argument parsing.
class Indexer {
 public:
  explicit Indexer(StepFile::Impl& file)
      : file_(file), begin_(file.bytes.data()), p_(begin_), end_(begin_ + file.bytes.size()) {}

  absl::Status Run() {
    SkipSpace();
    absl::Status status = ExpectKeyword("ISO-10303-21", "the file to start with ISO-10303-21;");
    if (!status.ok()) return status;
    if (!(status = ExpectChar(';', "after ISO-10303-21")).ok()) return status;
    SkipSpace();
    if (!(status = ExpectKeyword("HEADER", "HEADER; after ISO-10303-21;")).ok()) return status;
    if (!(status = ExpectChar(';', "after HEADER")).ok()) return status;
    if (!(status = Header()).ok()) return status;
    bool any_data = false;
    while (true) {
      SkipSpace();
      if (p_ >= end_) {
        return Error(any_data ? "missing END-ISO-10303-21; at the end of the file" : "missing DATA section");
      }
      if (StartsWithKeyword("END-ISO-10303-21")) {
        p_ += std::strlen("END-ISO-10303-21");
        if (!(status = ExpectChar(';', "after END-ISO-10303-21")).ok()) return status;
        break;
      }
      if (!StartsWithKeyword("DATA")) return Error(absl::StrCat("expected DATA; or END-ISO-10303-21;, found ", Describe(p_, end_)));
      p_ += 4;
      SkipSpace();
      if (p_ < end_ && *p_ == '(') {  // DATA('name', (schemas)); of edition 3
        const char* close = SkipBalanced(p_);
        if (close == nullptr) return Error("DATA section parameters not closed");
        p_ = close;
      }
      if (!(status = ExpectChar(';', "after DATA")).ok()) return status;
      if (!(status = Data()).ok()) return status;
      any_data = true;
    }
    if (!any_data) return Error("missing DATA section");
    return absl::OkStatus();
  }

 private:
  absl::Status Error(const std::string& what) const { return file_.ErrorAt(p_, what); }

  void SkipSpace() {
    while (p_ < end_) {
      if (IsSpace(*p_)) {
        ++p_;
      } else if (*p_ == '/' && p_ + 1 < end_ && p_[1] == '*') {
        std::string_view rest(p_ + 2, end_ - p_ - 2);
        size_t close = rest.find("*/");
        p_ = close == std::string_view::npos ? end_ : p_ + 2 + close + 2;
      } else {
        break;
      }
    }
  }

  bool StartsWithKeyword(std::string_view keyword) const {
    if (static_cast<size_t>(end_ - p_) < keyword.size()) return false;
    for (size_t i = 0; i < keyword.size(); ++i) {
      char c = p_[i];
      if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
      if (c != keyword[i]) return false;
    }
    const char* after = p_ + keyword.size();
    return after == end_ || !IsKeywordChar(*after);
  }

  absl::Status ExpectKeyword(std::string_view keyword, const char* what) {
    if (!StartsWithKeyword(keyword)) return Error(absl::StrCat("expected ", what, ", found ", Describe(p_, end_)));
    p_ += keyword.size();
    return absl::OkStatus();
  }

  absl::Status ExpectChar(char c, const char* context) {
    SkipSpace();
    if (p_ >= end_ || *p_ != c) {
      return Error(absl::StrCat("expected '", std::string(1, c), "' ", context, ", found ", Describe(p_, end_)));
    }
    ++p_;
    return absl::OkStatus();
  }

  // Returns one past the ')' matching the '(' at `open`, skipping strings, binaries and comments; nullptr
  // if the file ends first.
  const char* SkipBalanced(const char* open) {
    int depth = 0;
    const char* q = open;
    while (q < end_) {
      const unsigned char c = static_cast<unsigned char>(*q);
      if (!kSkip.special[c]) {
        ++q;
        continue;
      }
      switch (c) {
        case '(':
          ++depth;
          ++q;
          break;
        case ')':
          ++q;
          if (--depth == 0) return q;
          break;
        case '\'': {
          // A string: '' inside is an escaped apostrophe, so a closing quote is one not followed by another.
          ++q;
          while (true) {
            const char* quote = static_cast<const char*>(std::memchr(q, '\'', end_ - q));
            if (quote == nullptr) {
              unclosed_string_ = true;
              return nullptr;
            }
            if (quote + 1 < end_ && quote[1] == '\'') {
              q = quote + 2;
              continue;
            }
            q = quote + 1;
            break;
          }
          break;
        }
        case '"': {
          const char* quote = static_cast<const char*>(std::memchr(q + 1, '"', end_ - q - 1));
          if (quote == nullptr) return nullptr;
          q = quote + 1;
          break;
        }
        case '/':
          if (q + 1 < end_ && q[1] == '*') {
            std::string_view rest(q + 2, end_ - q - 2);
            size_t close = rest.find("*/");
            if (close == std::string_view::npos) return nullptr;
            q = q + 2 + close + 2;
          } else {
            ++q;
          }
          break;
        default:  // '\n'
          ++q;
          break;
      }
    }
    return nullptr;
  }

  absl::Status Header() {
    while (true) {
      SkipSpace();
      if (p_ >= end_) return Error("missing ENDSEC; at the end of the HEADER section");
      if (StartsWithKeyword("ENDSEC")) {
        p_ += 6;
        return ExpectChar(';', "after ENDSEC");
      }
      if (!IsKeywordStart(*p_)) return Error(absl::StrCat("expected a header entity or ENDSEC;, found ", Describe(p_, end_)));
      const char* name_start = p_;
      while (p_ < end_ && IsKeywordChar(*p_)) ++p_;
      std::string name = Upper(std::string_view(name_start, p_ - name_start));
      SkipSpace();
      if (p_ >= end_ || *p_ != '(') return Error(absl::StrCat("expected '(' after ", name));
      const char* args = p_;
      const char* close = SkipBalanced(p_);
      if (close == nullptr) return file_.ErrorAt(args, absl::StrCat(name, ": argument list not closed"));
      p_ = close;
      absl::Status status = ExpectChar(';', absl::StrCat("after ", name, "(...)").c_str());
      if (!status.ok()) return status;
      if (name == "FILE_SCHEMA") {
        std::vector<StepValue> values;
        ValueParser parser(file_, args, close);
        if (!(status = parser.ParseList(&values, 0)).ok()) return status;
        if (!values.empty() && values[0].kind == StepValue::Kind::kList) {
          for (const StepValue& v : values[0].items) {
            if (v.kind == StepValue::Kind::kString) file_.schemas.push_back(Upper(v.text));
          }
        }
      } else if (name == "FILE_NAME") {
        // FILE_NAME(name, time_stamp, author, organization, preprocessor_version, originating_system, ...)
        std::vector<StepValue> values;
        ValueParser parser(file_, args, close);
        if (!(status = parser.ParseList(&values, 0)).ok()) return status;
        // Revit writes its name as the preprocessor and a build number as the originating system.
        auto has_letter = [](const std::string& text) {
          return std::any_of(text.begin(), text.end(), [](char c) { return (c | 0x20) >= 'a' && (c | 0x20) <= 'z'; });
        };
        for (size_t i : {size_t{5}, size_t{4}}) {
          if (values.size() > i && values[i].kind == StepValue::Kind::kString && has_letter(values[i].text)) {
            file_.authoring_application = values[i].text;
            break;
          }
        }
      }
    }
  }

  uint32_t InternType(std::string_view raw) {
    bool lower = false;
    for (char c : raw) lower = lower || (c >= 'a' && c <= 'z');
    std::string upper_storage;
    std::string_view name = raw;
    if (lower) {
      upper_storage = Upper(raw);
      name = upper_storage;
    }
    auto it = file_.type_index.find(absl::string_view(name.data(), name.size()));
    if (it != file_.type_index.end()) return it->second;
    uint32_t index = static_cast<uint32_t>(file_.type_names.size());
    file_.type_names.emplace_back(name);
    file_.type_index.emplace(std::string(name), index);
    return index;
  }

  absl::Status Data() {
    while (true) {
      SkipSpace();
      if (p_ >= end_) return Error("missing ENDSEC; at the end of the DATA section");
      if (*p_ != '#') {
        if (StartsWithKeyword("ENDSEC")) {
          p_ += 6;
          return ExpectChar(';', "after ENDSEC");
        }
        return Error(absl::StrCat("expected '#' starting a record or ENDSEC;, found ", Describe(p_, end_)));
      }
      StepRecord record;
      record.offset = static_cast<uint32_t>(p_ - begin_);
      ++p_;
      const char* digits = p_;
      auto [next, ec] = std::from_chars(p_, end_, record.id);
      if (ec != std::errc() || next == digits) return Error("expected the record's number after '#'");
      p_ = next;
      absl::Status status = ExpectChar('=', absl::StrCat("after #", record.id).c_str());
      if (!status.ok()) return status;
      SkipSpace();
      if (p_ < end_ && *p_ == '(') {
        record.type = StepFile::kComplexType;
      } else {
        if (p_ >= end_ || !IsKeywordStart(*p_)) {
          return Error(absl::StrCat("expected a type name after #", record.id, "=, found ", Describe(p_, end_)));
        }
        const char* name = p_;
        while (p_ < end_ && IsKeywordChar(*p_)) ++p_;
        record.type = InternType(std::string_view(name, p_ - name));
        SkipSpace();
        if (p_ >= end_ || *p_ != '(') {
          return Error(absl::StrCat("expected '(' after the type name of #", record.id, ", found ", Describe(p_, end_)));
        }
      }
      const char* open = p_;
      unclosed_string_ = false;
      const char* close = SkipBalanced(p_);
      if (close == nullptr) {
        return file_.ErrorAt(open, absl::StrCat("#", record.id, ": ",
                                                unclosed_string_ ? "a string is not closed" : "argument list not closed",
                                                " before the end of the file"));
      }
      record.args_begin = static_cast<uint32_t>(open - begin_);
      record.args_end = static_cast<uint32_t>(close - begin_);
      p_ = close;
      if (!(status = ExpectChar(';', absl::StrCat("after record #", record.id).c_str())).ok()) return status;
      file_.records.push_back(record);
    }
  }

  StepFile::Impl& file_;
  const char* begin_;
  const char* p_;
  const char* end_;
  bool unclosed_string_ = false;
};

}  // namespace

StepFile::StepFile(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
StepFile::StepFile(StepFile&&) noexcept = default;
StepFile& StepFile::operator=(StepFile&&) noexcept = default;
StepFile::~StepFile() = default;

absl::StatusOr<StepFile> StepFile::Parse(std::string bytes) {
  if (bytes.size() >= kMaxBytes) {
    return absl::InvalidArgumentError(absl::StrCat("file of ", bytes.size(), " bytes is larger than the ", kMaxBytes,
                                                   " bytes a STEP file may have here"));
  }
  auto impl = std::make_unique<Impl>();
  impl->bytes = std::move(bytes);
  impl->records.reserve(impl->bytes.size() / 80);
  Indexer indexer(*impl);
  absl::Status status = indexer.Run();
  if (!status.ok()) return status;

  uint64_t max_id = 0;
  for (const StepRecord& record : impl->records) max_id = std::max(max_id, record.id);
  const bool dense = max_id < 4 * impl->records.size() + 1024;
  if (dense) impl->dense_ids.assign(max_id + 1, 0);
  for (uint32_t i = 0; i < impl->records.size(); ++i) {
    const StepRecord& record = impl->records[i];
    uint32_t* slot = nullptr;
    if (dense) {
      slot = &impl->dense_ids[record.id];
    } else {
      slot = &impl->sparse_ids[record.id];
    }
    if (*slot != 0) {
      const StepRecord& first = impl->records[*slot - 1];
      return absl::InvalidArgumentError(absl::StrCat("line ", impl->LineOf(record.offset), ": #", record.id,
                                                     " is defined twice (first on line ", impl->LineOf(first.offset),
                                                     ")"));
    }
    *slot = i + 1;
  }
  impl->by_type.resize(impl->type_names.size());
  for (const StepRecord& record : impl->records) {
    if (record.type != kComplexType) impl->by_type[record.type].push_back(&record);
  }
  return StepFile(std::move(impl));
}

const std::vector<std::string>& StepFile::schemas() const { return impl_->schemas; }
const std::string& StepFile::authoring_application() const { return impl_->authoring_application; }
const std::vector<StepRecord>& StepFile::records() const { return impl_->records; }
const std::vector<std::string>& StepFile::type_names() const { return impl_->type_names; }
size_t StepFile::size_bytes() const { return impl_->bytes.size(); }
int StepFile::LineOf(uint32_t offset) const { return impl_->LineOf(offset); }

const StepRecord* StepFile::Find(uint64_t id) const {
  uint32_t slot = 0;
  if (!impl_->dense_ids.empty() || impl_->sparse_ids.empty()) {
    if (id < impl_->dense_ids.size()) slot = impl_->dense_ids[id];
  } else {
    auto it = impl_->sparse_ids.find(id);
    if (it != impl_->sparse_ids.end()) slot = it->second;
  }
  return slot == 0 ? nullptr : &impl_->records[slot - 1];
}

const std::vector<const StepRecord*>& StepFile::OfType(std::string_view type) const {
  static const std::vector<const StepRecord*> kNone;
  auto it = impl_->type_index.find(Upper(type));
  return it == impl_->type_index.end() ? kNone : impl_->by_type[it->second];
}

std::string_view StepFile::TypeName(const StepRecord& record) const {
  if (record.type == kComplexType) return {};
  return impl_->type_names[record.type];
}

absl::StatusOr<std::vector<StepValue>> StepFile::Arguments(const StepRecord& record) const {
  if (record.type == kComplexType) {
    return impl_->ErrorAt(impl_->bytes.data() + record.offset,
                          absl::StrCat("#", record.id, " is a complex instance; read its parts"));
  }
  std::vector<StepValue> values;
  const char* begin = impl_->bytes.data() + record.args_begin;
  const char* end = impl_->bytes.data() + record.args_end;
  ValueParser parser(*impl_, begin, end);
  absl::Status status = parser.ParseList(&values, 0);
  if (!status.ok()) return status;
  return values;
}

absl::StatusOr<std::vector<StepPart>> StepFile::Parts(const StepRecord& record) const {
  std::vector<StepPart> parts;
  if (record.type != kComplexType) {
    auto arguments = Arguments(record);
    if (!arguments.ok()) return arguments.status();
    parts.push_back({std::string(TypeName(record)), std::move(*arguments)});
    return parts;
  }
  const char* begin = impl_->bytes.data() + record.args_begin;
  const char* end = impl_->bytes.data() + record.args_end;
  ValueParser parser(*impl_, begin, end);
  absl::Status status = parser.ParseParts(&parts);
  if (!status.ok()) return status;
  return parts;
}

}  // namespace sitenav::bim
