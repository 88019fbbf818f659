// Replays the fuzz entry point over seeds and seeded random mutations of them, bounded in time: the
// reader must return (an error or a file) for every input, never crash or hang.
#include <chrono>
#include <fstream>
#include <random>
#include <sstream>

#include "gtest/gtest.h"
#include "services/bim_ingest/step_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace sitenav::bim {
namespace {

std::vector<std::string> Seeds() {
  std::vector<std::string> seeds = {
      "ISO-10303-21;\nHEADER;\nFILE_SCHEMA(('IFC4'));\nENDSEC;\nDATA;\n#1=IFCX($,*,1,-2.5E3,.T.,#2,'a''b\\X2\\00FC\\X0\\',"
      "\"0F\",(),((1)),IFCLABEL('x'));\n#2=(IFCA(1)IFCB('c'));\n/* c */\nENDSEC;\nEND-ISO-10303-21;\n",
      "ISO-10303-21;HEADER;ENDSEC;DATA;#1=A();ENDSEC;END-ISO-10303-21;",
  };
  // The first 64 KiB of each shared real file: real structure, fast to mutate.
  for (const char* name : {"AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"}) {
    std::ifstream in(std::string(SITENAV_IFC_DATA_DIR) + "/" + name, std::ios::binary);
    std::string text(64 * 1024, '\0');
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<size_t>(in.gcount()));
    EXPECT_FALSE(text.empty()) << name;
    seeds.push_back(text);
  }
  return seeds;
}

std::string Mutate(std::string input, std::mt19937_64& rng) {
  static const std::string kTokens[] = {"(", ")", "'", "''", ",", ";", "#", "=", "$", "*", ".", "\\X2\\", "\\X0\\",
                                        "\\S\\", "/*", "*/", "\"", "ENDSEC;", "\r\n", "#99999999999999999999", "E"};
  int edits = 1 + static_cast<int>(rng() % 8);
  for (int i = 0; i < edits && !input.empty(); ++i) {
    size_t at = rng() % input.size();
    switch (rng() % 5) {
      case 0: input[at] = static_cast<char>(rng() % 256); break;
      case 1: input.erase(at, 1 + rng() % 16); break;
      case 2: input.insert(at, kTokens[rng() % (sizeof(kTokens) / sizeof(kTokens[0]))]); break;
      case 3: input.resize(at); break;  // truncation
      case 4: input.insert(at, input.substr(rng() % input.size(), 1 + rng() % 64)); break;
    }
  }
  return input;
}

TEST(StepFuzzTest, SeedsAndMutationsNeverCrash) {
  std::vector<std::string> seeds = Seeds();
  std::mt19937_64 rng(20261213);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  int runs = 0;
  for (const std::string& seed : seeds) {
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(seed.data()), seed.size());
    ++runs;
  }
  // The valid seeds do parse: the loop below mutates working inputs, not noise.
  EXPECT_TRUE(StepFile::Parse(seeds[0]).ok());
  EXPECT_TRUE(StepFile::Parse(seeds[1]).ok());
  while (runs < 150000 && std::chrono::steady_clock::now() < deadline) {
    std::string input = Mutate(seeds[rng() % seeds.size()], rng);
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(input.data()), input.size());
    ++runs;
  }
  EXPECT_GT(runs, 1000);
  std::printf("replayed %d inputs\n", runs);
}

TEST(StepFuzzTest, EmptyHugeAndBinaryInputsGiveErrors) {
  EXPECT_FALSE(StepFile::Parse("").ok());
  EXPECT_FALSE(StepFile::Parse(std::string(1 << 20, '\0')).ok());
  EXPECT_FALSE(StepFile::Parse(std::string(8 << 20, '(')).ok());
  std::string huge_record = "ISO-10303-21;HEADER;ENDSEC;DATA;#1=A(" + std::string(16 << 20, '(');
  auto status = StepFile::Parse(huge_record).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("not closed"), absl::string_view::npos) << status;
}

}  // namespace
}  // namespace sitenav::bim
