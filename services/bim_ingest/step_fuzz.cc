// libFuzzer entry point for the STEP reader: index the input, then read every record's arguments.
// Built as a fuzzer with clang (-DSITENAV_FUZZ=ON); replayed over a corpus and mutations by
// bim_step_fuzz_test under any compiler.
#include <cstddef>
#include <cstdint>
#include <string>

#include "services/bim_ingest/step_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto file = sitenav::bim::StepFile::Parse(std::string(reinterpret_cast<const char*>(data), size));
  if (!file.ok()) return 0;
  for (const sitenav::bim::StepRecord& record : file->records()) {
    auto parts = file->Parts(record);
    if (parts.ok()) {
      for (const auto& part : *parts) (void)file->OfType(part.type);
    }
    (void)file->LineOf(record.offset);
  }
  return 0;
}
