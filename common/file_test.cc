#include "common/file.h"

#include <filesystem>
#include <string>

#include "gtest/gtest.h"

namespace sitenav {
namespace {

std::filesystem::path Scratch(const std::string& name) {
  std::filesystem::path folder = std::filesystem::path(::testing::TempDir()) / "file_test";
  std::filesystem::create_directories(folder);
  return folder / name;
}

TEST(FileTest, WritesAtomicallyAndReadsBack) {
  const std::filesystem::path path = Scratch("a.bin");
  std::string bytes;
  for (int i = 0; i < 300000; ++i) bytes.push_back(static_cast<char>(i % 256));
  ASSERT_TRUE(WriteFileAtomically(path, bytes).ok());
  ASSERT_TRUE(WriteFileAtomically(path, "replaced").ok());
  auto back = ReadFile(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, "replaced");
  // No temporary file is left beside it.
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(path.parent_path())) {
    entries += entry.path().filename().string().find(".tmp-") == std::string::npos ? 0 : 1;
  }
  EXPECT_EQ(entries, 0);
}

TEST(FileTest, ErrorsNameThePathAndReason) {
  auto missing = ReadFile(Scratch("missing.bin"));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("missing.bin"), std::string::npos);

  ASSERT_TRUE(WriteFileAtomically(Scratch("big.bin"), std::string(1000, 'x')).ok());
  auto big = ReadFile(Scratch("big.bin"), 999);
  EXPECT_EQ(big.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(big.status().message().find("999"), std::string::npos);
  EXPECT_TRUE(ReadFile(Scratch("big.bin"), 1000).ok());

  EXPECT_EQ(ReadFile(Scratch("")).status().code(), absl::StatusCode::kInvalidArgument);  // a folder
  EXPECT_FALSE(WriteFileAtomically(Scratch("no/such/folder.bin"), "x").ok());
}

}  // namespace
}  // namespace sitenav
