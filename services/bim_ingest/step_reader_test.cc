#include "services/bim_ingest/step_reader.h"

#include <clocale>
#include <fstream>
#include <regex>
#include <sstream>

#include "gtest/gtest.h"

namespace sitenav::bim {
namespace {

std::string File(const std::string& data, const std::string& schema = "IFC4") {
  return "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nFILE_NAME('t','2026-01-01T00:00:00',(''),(''),'','','');\n"
         "FILE_SCHEMA(('" + schema + "'));\nENDSEC;\nDATA;\n" + data + "ENDSEC;\nEND-ISO-10303-21;\n";
}

StepFile MustParse(const std::string& text) {
  auto file = StepFile::Parse(text);
  EXPECT_TRUE(file.ok()) << file.status();
  if (!file.ok()) std::abort();
  return std::move(*file);
}

std::vector<StepValue> Args(const StepFile& file, uint64_t id) {
  const StepRecord* record = file.Find(id);
  EXPECT_NE(record, nullptr) << "#" << id;
  auto args = file.Arguments(*record);
  EXPECT_TRUE(args.ok()) << args.status();
  return args.ok() ? *args : std::vector<StepValue>{};
}

std::string ErrorOf(const std::string& text) {
  auto file = StepFile::Parse(text);
  EXPECT_FALSE(file.ok()) << "parsed: " << text.substr(0, 200);
  return file.ok() ? "" : std::string(file.status().message());
}

TEST(StepReaderTest, IndexesRecordsAndHeader) {
  StepFile file = MustParse(File("#1=IFCPERSON($,'Oleg',$);\n#20= IfcWall('x',#1);\n#3 = IFCWALL('y',#1);\n"));
  EXPECT_EQ(file.schemas(), std::vector<std::string>{"IFC4"});
  ASSERT_EQ(file.records().size(), 3u);
  EXPECT_EQ(file.TypeName(*file.Find(1)), "IFCPERSON");
  // Type names are case-insensitive: IfcWall and IFCWALL are one type, found in file order.
  const auto& walls = file.OfType("ifcwall");
  ASSERT_EQ(walls.size(), 2u);
  EXPECT_EQ(walls[0]->id, 20u);
  EXPECT_EQ(walls[1]->id, 3u);
  EXPECT_TRUE(file.OfType("IFCDOOR").empty());
  EXPECT_EQ(file.Find(2), nullptr);
  EXPECT_EQ(file.Find(999999), nullptr);
}

TEST(StepReaderTest, EveryKindOfValue) {
  StepFile file = MustParse(File(
      "#1=IFCX($,*,42,-7,+3,1.,-0.5E-3,2.5e2,1E3,.ELEMENT.,.t.,#12,'it''s',\"0AF\",(),(1,(2,())),"
      "IFCLABEL('x'),IFCPOSITIVELENGTHMEASURE(2.5),(IFCREAL(1.),#2));\n"));
  std::vector<StepValue> v = Args(file, 1);
  ASSERT_EQ(v.size(), 19u);
  using K = StepValue::Kind;
  EXPECT_EQ(v[0].kind, K::kNull);
  EXPECT_EQ(v[1].kind, K::kDerived);
  EXPECT_TRUE(v[0].is_null() && v[1].is_null());
  EXPECT_EQ(v[2].kind, K::kInteger);
  EXPECT_EQ(v[2].integer, 42);
  EXPECT_EQ(v[3].integer, -7);
  EXPECT_EQ(v[4].integer, 3);
  EXPECT_EQ(v[5].kind, K::kReal);
  EXPECT_DOUBLE_EQ(v[5].real, 1.0);
  EXPECT_DOUBLE_EQ(v[6].real, -0.0005);
  EXPECT_DOUBLE_EQ(v[7].real, 250.0);
  EXPECT_EQ(v[8].kind, K::kReal);
  EXPECT_DOUBLE_EQ(v[8].real, 1000.0);
  EXPECT_EQ(v[9].kind, K::kEnum);
  EXPECT_EQ(v[9].text, "ELEMENT");
  EXPECT_EQ(v[10].text, "T");
  EXPECT_EQ(v[11].kind, K::kReference);
  EXPECT_EQ(v[11].reference, 12u);
  EXPECT_EQ(v[12].kind, K::kString);
  EXPECT_EQ(v[12].text, "it's");
  EXPECT_EQ(v[13].kind, K::kBinary);
  EXPECT_EQ(v[13].text, "0AF");
  EXPECT_EQ(v[14].kind, K::kList);
  EXPECT_TRUE(v[14].items.empty());
  ASSERT_EQ(v[15].items.size(), 2u);
  EXPECT_EQ(v[15].items[1].items[0].integer, 2);
  EXPECT_TRUE(v[15].items[1].items[1].items.empty());
  EXPECT_EQ(v[16].kind, K::kTyped);
  EXPECT_EQ(v[16].text, "IFCLABEL");
  EXPECT_EQ(v[16].items[0].text, "x");
  double length = 0;
  EXPECT_TRUE(v[17].items[0].AsNumber(&length));
  EXPECT_DOUBLE_EQ(length, 2.5);
  EXPECT_EQ(v[18].items[0].kind, K::kTyped);
  EXPECT_EQ(v[18].items[1].reference, 2u);
  EXPECT_FALSE(v[12].AsNumber(&length));
}

TEST(StepReaderTest, MultiLineRecordsCommentsAndCrlf) {
  std::string data =
      "/* a comment; with (parens) and 'quotes' */\r\n#1= IFCWALL(\r\n  'a;b)',\r\n  /* inside */ (1,\r\n 2),\r\n"
      "  $ ) ;\r\n#2=IFCDOOR('multi\r\nline');\r\n";
  StepFile file = MustParse(File(data));
  std::vector<StepValue> v = Args(file, 1);
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0].text, "a;b)");
  EXPECT_EQ(v[1].items.size(), 2u);
  EXPECT_EQ(Args(file, 2)[0].text, "multi\r\nline");
  EXPECT_EQ(file.LineOf(file.Find(2)->offset), 14);
}

TEST(StepReaderTest, ComplexInstances) {
  StepFile file = MustParse(File("#5=(IFCA(1,'x') IFCB() ifcC((#1)));\n#1=IFCD();\n"));
  const StepRecord* record = file.Find(5);
  ASSERT_NE(record, nullptr);
  EXPECT_EQ(record->type, StepFile::kComplexType);
  EXPECT_EQ(file.TypeName(*record), "");
  EXPECT_FALSE(file.Arguments(*record).ok());
  auto parts = file.Parts(*record);
  ASSERT_TRUE(parts.ok()) << parts.status();
  ASSERT_EQ(parts->size(), 3u);
  EXPECT_EQ((*parts)[0].type, "IFCA");
  EXPECT_EQ((*parts)[0].arguments[1].text, "x");
  EXPECT_TRUE((*parts)[1].arguments.empty());
  EXPECT_EQ((*parts)[2].type, "IFCC");
  EXPECT_EQ((*parts)[2].arguments[0].items[0].reference, 1u);
  // A simple record read as parts gives itself.
  auto simple = file.Parts(*file.Find(1));
  ASSERT_TRUE(simple.ok());
  EXPECT_EQ((*simple)[0].type, "IFCD");
}

TEST(StepReaderTest, NumbersIgnoreTheProcessLocale) {
  // A locale with a decimal comma must not change how 1.5 reads (the C locale is the file's).
  const char* old = std::setlocale(LC_NUMERIC, nullptr);
  std::string saved = old ? old : "C";
  bool switched = std::setlocale(LC_NUMERIC, "de_DE.UTF-8") != nullptr ||
                  std::setlocale(LC_NUMERIC, "fr_FR.UTF-8") != nullptr;
  StepFile file = MustParse(File("#1=IFCX(1.5,-2.25E1);\n"));
  std::vector<StepValue> v = Args(file, 1);
  EXPECT_DOUBLE_EQ(v[0].real, 1.5);
  EXPECT_DOUBLE_EQ(v[1].real, -22.5);
  std::setlocale(LC_NUMERIC, saved.c_str());
  if (!switched) GTEST_LOG_(INFO) << "no comma-decimal locale installed; checked under " << saved;
}

TEST(StepStringTest, DecodesEveryEscapeToUtf8) {
  auto decode = [](const std::string& raw) {
    auto out = DecodeStepString(raw);
    EXPECT_TRUE(out.ok()) << raw << ": " << out.status();
    return out.ok() ? *out : std::string("<error>");
  };
  EXPECT_EQ(decode("K\\X2\\00FC\\X0\\che"), "K\xC3\xBC" "che");                    // Küche (ArchiCAD)
  EXPECT_EQ(decode("\\X2\\041B0435\\X0\\"), "\xD0\x9B\xD0\xB5");                    // Cyrillic Ле (Renga)
  EXPECT_EQ(decode("\\X2\\D83DDE00\\X0\\"), "\xF0\x9F\x98\x80");                    // surrogate pair
  EXPECT_EQ(decode("\\X4\\0001F600\\X0\\!"), "\xF0\x9F\x98\x80!");
  EXPECT_EQ(decode("caf\\X\\E9"), "caf\xC3\xA9");
  EXPECT_EQ(decode("\\S\\a"), "\xC3\xA1");                                          // 0x61 + 128 = á
  EXPECT_EQ(decode("\\PE\\\\S\\0"), "\xD0\x90");                                   // 8859-5: 0xB0 = А
  EXPECT_EQ(decode("\\PB\\\\S\\9\\PA\\\\S\\9"), "\xC5\xA1\xC2\xB9");              // 8859-2 š, then 8859-1 ¹
  EXPECT_EQ(decode("a''b\\\\c"), "a'b\\c");
  EXPECT_EQ(decode("line\\N\\two"), "line\ntwo");
  EXPECT_EQ(decode("raw \xC3\xA4 stays"), "raw \xC3\xA4 stays");
  // Raw bytes that are not UTF-8 are Latin-1 (an unescaped "Küche"); the result is always UTF-8.
  EXPECT_EQ(decode("K\xFC" "che"), "K\xC3\xBC" "che");
  EXPECT_EQ(decode("\xC3(\xED\xA0\x80\xF4\x90"), "\xC3\x83(\xC3\xAD\xC2\xA0\xC2\x80\xC3\xB4\xC2\x90");
  EXPECT_EQ(decode(""), "");
}

TEST(StepStringTest, BadEscapesAreErrors) {
  for (const char* raw : {"\\X2\\00F\\X0\\", "\\X2\\00FC", "\\X\\G1", "\\Q\\", "end\\", "\\X2\\DC00\\X0\\",
                          "\\X2\\D83D\\X0\\", "\\X4\\00110000\\X0\\", "\\X4\\0000D800\\X0\\", "\\S\\"}) {
    auto out = DecodeStepString(raw);
    EXPECT_FALSE(out.ok()) << raw;
    EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument) << raw;
  }
}

TEST(StepReaderTest, ErrorsNameTheLineAndWhatWasExpected) {
  EXPECT_NE(ErrorOf("").find("ISO-10303-21"), std::string::npos);
  EXPECT_NE(ErrorOf("garbage").find("line 1"), std::string::npos);
  // Line 8 is the first DATA line of File().
  std::string missing_semicolon = ErrorOf(File("#1=IFCX(1)\n#2=IFCY();\n"));
  EXPECT_NE(missing_semicolon.find("line 9"), std::string::npos) << missing_semicolon;
  EXPECT_NE(missing_semicolon.find("expected ';' after record #1"), std::string::npos) << missing_semicolon;
  std::string no_equals = ErrorOf(File("#1 IFCX();\n"));
  EXPECT_NE(no_equals.find("expected '=' after #1"), std::string::npos) << no_equals;
  std::string unclosed = ErrorOf(File("#1=IFCX('abc);\n"));
  EXPECT_NE(unclosed.find("string is not closed"), std::string::npos) << unclosed;
  std::string twice = ErrorOf(File("#1=IFCX();\n#1=IFCY();\n"));
  EXPECT_NE(twice.find("#1 is defined twice (first on line 8)"), std::string::npos) << twice;
  std::string no_end = ErrorOf("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\n#1=IFCX();\n");
  EXPECT_NE(no_end.find("ENDSEC"), std::string::npos) << no_end;
  std::string bad_type = ErrorOf(File("#1=5();\n"));
  EXPECT_NE(bad_type.find("expected a type name after #1="), std::string::npos) << bad_type;
}

TEST(StepReaderTest, BadArgumentsAreReportedWhenRead) {
  StepFile file = MustParse(File("#1=IFCX(1,,2);\n#2=IFCX(.E);\n#3=IFCX(1.5.5);\n#4=IFCX(99999999999999999999);\n"
                                 "#5=IFCX('\\X2\\00F\\X0\\');\n#6=IFCX(\"XY\");\n"));
  for (uint64_t id = 1; id <= 6; ++id) {
    auto args = file.Arguments(*file.Find(id));
    EXPECT_FALSE(args.ok()) << "#" << id;
    EXPECT_NE(args.status().message().find("line " + std::to_string(7 + id)), absl::string_view::npos)
        << args.status();
  }
}

TEST(StepReaderTest, DeepNestingIsRefusedNotRecursed) {
  std::string deep = "#1=IFCX(" + std::string(10000, '(') + std::string(10000, ')') + ");\n";
  StepFile file = MustParse(File(deep));
  auto args = file.Arguments(*file.Find(1));
  EXPECT_FALSE(args.ok());
  EXPECT_NE(args.status().message().find("nested deeper"), absl::string_view::npos);
}

// The shared real exports: every record indexed and every argument list parses; counts agree with an
// independent count over the text.
class RealFileTest : public ::testing::TestWithParam<const char*> {};

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

size_t CountEntities(const std::string& text, const std::string& type) {
  std::regex pattern("=\\s*" + type + "\\s*\\(", std::regex::icase);
  return std::distance(std::sregex_iterator(text.begin(), text.end(), pattern), std::sregex_iterator());
}

TEST_P(RealFileTest, ParsesEveryRecord) {
  std::string path = std::string(SITENAV_IFC_DATA_DIR) + "/" + GetParam();
  std::string text = ReadAll(path);
  ASSERT_FALSE(text.empty()) << "cannot read " << path;
  StepFile file = MustParse(text);
  EXPECT_TRUE(file.schemas()[0] == "IFC4" || file.schemas()[0] == "IFC2X3") << file.schemas()[0];
  std::regex record_start("(^|;)\\s*#\\d+\\s*=");
  size_t records = std::distance(std::sregex_iterator(text.begin(), text.end(), record_start), std::sregex_iterator());
  EXPECT_EQ(file.records().size(), records);
  for (const char* type : {"IFCSPACE", "IFCDOOR", "IFCWINDOW", "IFCBUILDINGSTOREY", "IFCRELSPACEBOUNDARY"}) {
    EXPECT_EQ(file.OfType(type).size(), CountEntities(text, type)) << type;
  }
  for (const StepRecord& record : file.records()) {
    auto parts = file.Parts(record);
    ASSERT_TRUE(parts.ok()) << parts.status();
  }
}

INSTANTIATE_TEST_SUITE_P(SharedIfc, RealFileTest,
                         ::testing::Values("AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"));

}  // namespace
}  // namespace sitenav::bim
