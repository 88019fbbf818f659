// STEP Part-21 reader (ISO 10303-21), the text format IFC files are written in.
//
// One pass over the bytes builds an index id -> record (type name and where its arguments are); the
// arguments of a record are parsed only when asked for. Type names are compared case-insensitively
// (stored upper-case), numbers are read in the C locale whatever the process locale, strings are decoded
// to UTF-8 (\X2\..\X0\, \X4\..\X0\, \X\hh, \S\, \P?\ code pages, '' and \\).
//
//   SITENAV_ASSIGN_OR_RETURN(StepFile file, StepFile::Parse(std::move(bytes)));
//   for (const StepRecord* wall : file.OfType("IFCWALL")) {
//     SITENAV_ASSIGN_OR_RETURN(std::vector<StepValue> args, file.Arguments(*wall));
//     ...
//   }
//
// Errors are INVALID_ARGUMENT with the line (and column) and what was expected:
// "line 1234, column 9: expected '=' after #56". A StepFile is immutable after Parse and safe to read
// from several threads.
#ifndef SITENAV_SERVICES_BIM_INGEST_STEP_READER_H_
#define SITENAV_SERVICES_BIM_INGEST_STEP_READER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace sitenav::bim {

// One value in a record's argument list.
struct StepValue {
  enum class Kind {
    kNull,       // $ (unset)
    kDerived,    // * (derived in a supertype)
    kInteger,    // 42
    kReal,       // 1.5E-3
    kString,     // 'text', decoded to UTF-8 in `text`
    kEnum,       // .ELEMENT. / .T. ; the name without dots, upper-case, in `text`
    kReference,  // #123, in `reference`
    kBinary,     // "0A1B" ; the hex digits in `text`
    kList,       // (a, b, ...) ; the elements in `items`
    kTyped,      // IFCLABEL('x') ; type name upper-case in `text`, arguments in `items`
  };
  Kind kind = Kind::kNull;
  int64_t integer = 0;
  double real = 0.0;
  uint64_t reference = 0;
  std::string text;
  std::vector<StepValue> items;

  bool is_null() const { return kind == Kind::kNull || kind == Kind::kDerived; }
  // Integer or real as a double; false for any other kind.
  bool AsNumber(double* out) const;
};

// One entity instance of the DATA section, as indexed by the first pass.
struct StepRecord {
  uint64_t id = 0;
  // Index into StepFile::type_names(); kComplexType for a complex instance #1=(A(..)B(..));
  uint32_t type = 0;
  // Byte offsets of the opening '(' of the argument list and one past its closing ')'.
  uint32_t args_begin = 0;
  uint32_t args_end = 0;
  // Byte offset of the '#' that starts the record.
  uint32_t offset = 0;
};

// One part of a complex instance: a type and its arguments.
struct StepPart {
  std::string type;
  std::vector<StepValue> arguments;
};

class StepFile {
 public:
  static constexpr uint32_t kComplexType = 0xFFFFFFFFu;
  // Larger inputs are refused (offsets are 32-bit).
  static constexpr size_t kMaxBytes = size_t{1} << 31;

  // Indexes `bytes` (the whole file). INVALID_ARGUMENT with line and column on malformed input.
  static absl::StatusOr<StepFile> Parse(std::string bytes);

  StepFile(StepFile&&) noexcept;
  StepFile& operator=(StepFile&&) noexcept;
  ~StepFile();

  // Schema identifiers of FILE_SCHEMA, e.g. {"IFC4"} or {"IFC2X3"}.
  const std::vector<std::string>& schemas() const;
  // The application that wrote the file, from FILE_NAME: its originating_system, or its
  // preprocessor_version when the former holds no name (Revit writes a build number there); may be empty.
  const std::string& authoring_application() const;
  // Records in file order.
  const std::vector<StepRecord>& records() const;
  // The record #id, or nullptr.
  const StepRecord* Find(uint64_t id) const;
  // Records whose type is `type` (case-insensitive), in file order; empty when there are none.
  const std::vector<const StepRecord*>& OfType(std::string_view type) const;
  // Upper-case type name of `record` ("" for a complex instance).
  std::string_view TypeName(const StepRecord& record) const;
  // Every type name seen, indexed by StepRecord::type.
  const std::vector<std::string>& type_names() const;

  // Parses the arguments of a simple record (INVALID_ARGUMENT for a complex one).
  absl::StatusOr<std::vector<StepValue>> Arguments(const StepRecord& record) const;
  // Parses the parts of a complex instance (a simple record gives one part).
  absl::StatusOr<std::vector<StepPart>> Parts(const StepRecord& record) const;

  // 1-based line of a byte offset (for messages: "line 1234").
  int LineOf(uint32_t offset) const;
  size_t size_bytes() const;

  // The index and the bytes; defined in step_reader.cc only.
  struct Impl;

 private:
  explicit StepFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Decodes the body of a STEP string (between the quotes, escapes still in) to UTF-8.
// INVALID_ARGUMENT naming the bad escape.
absl::StatusOr<std::string> DecodeStepString(std::string_view raw);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_STEP_READER_H_
