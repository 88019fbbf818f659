#include "services/vlm_proxy/prompts.h"

#include <filesystem>
#include <string>

#include "common/file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/vlm_proxy/json_extract.h"

namespace sitenav::vlm {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using nlohmann::json;

PromptTemplate MustParse(std::string_view text) {
  absl::StatusOr<PromptTemplate> parsed = PromptTemplate::Parse("t", "1", text);
  EXPECT_TRUE(parsed.ok()) << parsed.status();
  return *parsed;
}

std::string System(std::string_view text, const json& context) {
  absl::StatusOr<RenderedPrompt> rendered = MustParse(text).Render(context);
  EXPECT_TRUE(rendered.ok()) << rendered.status();
  return rendered.ok() ? rendered->system : "";
}

TEST(PromptTemplateTest, SubstitutesNamesAndDottedPaths) {
  EXPECT_EQ(System("go {{n}} steps to {{goal.code}}, done={{done}}", {{"n", 2}, {"goal", {{"code", "D12"}}}, {"done", false}}),
            "go 2 steps to D12, done=false");
}

TEST(PromptTemplateTest, LoopsAndConditionalsWithoutBlankLines) {
  const char* text = "Memory:\n{{#memory}}\n- {{.}}\n{{/memory}}\n{{^memory}}\n- none\n{{/memory}}\n"
                     "{{#rules}}\n  * {{key}}: {{text}} ({{scene}})\n{{/rules}}\nend";
  EXPECT_EQ(System(text, {{"memory", {"a", "b"}}, {"scene", "site"}, {"rules", {{{"key", "door"}, {"text", "align"}}}}}),
            "Memory:\n- a\n- b\n  * door: align (site)\nend");
  EXPECT_EQ(System(text, {{"memory", json::array()}, {"scene", "site"}, {"rules", json::array()}}), "Memory:\n- none\nend");
}

TEST(PromptTemplateTest, SplitsSystemAndUserAndReadsComponents) {
  absl::StatusOr<PromptTemplate> tmpl =
      PromptTemplate::Parse("t", "3", "{{! components: a, b_c }}\nsys {{x}}\n--- user ---\nuser {{x}}\n");
  ASSERT_TRUE(tmpl.ok()) << tmpl.status();
  EXPECT_THAT(tmpl->components(), ElementsAre("a", "b_c"));
  absl::StatusOr<RenderedPrompt> rendered = tmpl->Render({{"x", "1"}});
  ASSERT_TRUE(rendered.ok());
  EXPECT_EQ(rendered->system, "sys 1");  // the leading comment line is gone, not blanked
  EXPECT_EQ(rendered->user, "user 1");
  EXPECT_EQ(rendered->version, "3");
}

TEST(PromptTemplateTest, ErrorsNameTheLine) {
  EXPECT_THAT(PromptTemplate::Parse("t", "1", "a\n{{#x}}\nb").status().message(), HasSubstr("line 2: '{{#x}}' is never closed"));
  EXPECT_THAT(PromptTemplate::Parse("t", "1", "{{#x}}{{/y}}").status().message(), HasSubstr("closes '{{#x}}'"));
  EXPECT_THAT(PromptTemplate::Parse("t", "1", "a {{b").status().message(), HasSubstr("'{{' without '}}'"));
  absl::StatusOr<RenderedPrompt> missing = MustParse("a\n\n{{missing}}").Render(json::object());
  EXPECT_THAT(missing.status().message(), HasSubstr("template t line 3: no value for 'missing'"));
  EXPECT_THAT(MustParse("{{list}}").Render({{"list", {1}}}).status().message(), HasSubstr("not printable"));
}

// The shipped folder loads; each schema's examples pass (checked at load) and each template names its
// components. The decide_actions prompt carries seed 000's five.
TEST(PromptLibraryTest, ShippedTemplatesLoad) {
  absl::StatusOr<PromptLibrary> library = PromptLibrary::Load(DefaultPromptDir());
  ASSERT_TRUE(library.ok()) << library.status();
  for (const char* id : {"decide_actions", "select_route", "write_route_text", "assess_traversability", "score_relevance",
                         "detect_target"}) {
    absl::StatusOr<const PromptTemplate*> tmpl = library->Get(id);
    ASSERT_TRUE(tmpl.ok()) << id;
    EXPECT_EQ((*tmpl)->version(), "1");
    EXPECT_TRUE((*tmpl)->output_schema().is_object()) << id;
    EXPECT_FALSE((*tmpl)->components().empty()) << id;
    EXPECT_EQ((*tmpl)->sha256_hex().size(), 64u);
  }
  EXPECT_THAT((*library->Get("decide_actions"))->components(),
              ElementsAre("task_overview", "action_space", "history_memory", "navigation_strategies", "output_format"));
  EXPECT_TRUE(library->Get("repair").ok());
  EXPECT_EQ(library->Get("nope").status().code(), absl::StatusCode::kNotFound);
}

class PromptFolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void Write(const std::string& name, const std::string& text) { ASSERT_TRUE(WriteFileAtomically(dir_ / name, text).ok()); }
  std::filesystem::path dir_;
};

TEST_F(PromptFolderTest, HighestVersionWins) {
  Write("x.v1.txt", "one");
  Write("x.v10.txt", "ten");
  Write("x.v2.txt", "two");
  Write("notes.md", "ignored");
  absl::StatusOr<PromptLibrary> library = PromptLibrary::Load(dir_);
  ASSERT_TRUE(library.ok()) << library.status();
  EXPECT_EQ(library->templates().size(), 1u);
  EXPECT_EQ((*library->Get("x"))->version(), "10");
  EXPECT_EQ((*library->Get("x"))->text(), "ten");
}

TEST_F(PromptFolderTest, RejectsSchemasThatWouldNotBeChecked) {
  Write("x.v1.txt", "hi");
  Write("x.v1.schema.json", R"({"type": "object", "properties": {"a": {"type": "string", "pattern": "^a"}},
                                "examples": [{"a": "abc"}]})");
  absl::Status status = PromptLibrary::Load(dir_).status();
  EXPECT_THAT(status.message(), HasSubstr("unsupported keyword 'pattern'"));
  Write("x.v1.schema.json", R"({"type": "object"})");
  EXPECT_THAT(PromptLibrary::Load(dir_).status().message(), HasSubstr("examples"));
  EXPECT_EQ(PromptLibrary::Load(dir_ / "missing").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace sitenav::vlm
