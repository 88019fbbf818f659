#include "common/config.h"

#include <cstdlib>

#include "absl/flags/flag.h"
#include "absl/flags/reflection.h"
#include "gtest/gtest.h"

ABSL_FLAG(int, test_answer, 42, "A flag for the configuration tests");
ABSL_FLAG(std::string, test_api_key, "", "A secret-looking flag");
ABSL_FLAG(std::string, test_api_key_file, "", "A path, not a secret");

namespace sitenav {
namespace {

class ConfigTest : public ::testing::Test {
 protected:
  void TearDown() override {
    for (const char* var : {"SITENAV_TEST_ANSWER", "SITENAV_BIM_ADDR", "SITENAV_TEST_API_KEY"}) unsetenv(var);
  }
  absl::FlagSaver saver_;
};

std::vector<char*> Parse(std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  return ParseConfig(static_cast<int>(argv.size()), argv.data(), "config test");
}

TEST_F(ConfigTest, EnvironmentVariableNames) {
  EXPECT_EQ(EnvVarForFlag("grpc_port"), "SITENAV_GRPC_PORT");
  EXPECT_EQ(EnvVarForFlag("bim_addr"), "SITENAV_BIM_ADDR");
}

TEST_F(ConfigTest, DefaultWhenNothingIsSet) {
  std::vector<std::string> args = {"prog"};
  Parse(args);
  EXPECT_EQ(absl::GetFlag(FLAGS_test_answer), 42);
}

TEST_F(ConfigTest, EnvironmentOverridesDefault) {
  setenv("SITENAV_TEST_ANSWER", "7", 1);
  std::vector<std::string> args = {"prog"};
  Parse(args);
  EXPECT_EQ(absl::GetFlag(FLAGS_test_answer), 7);
}

TEST_F(ConfigTest, CommandLineOverridesEnvironment) {
  setenv("SITENAV_TEST_ANSWER", "7", 1);
  std::vector<std::string> args = {"prog", "--test_answer=9", "positional"};
  std::vector<char*> rest = Parse(args);
  EXPECT_EQ(absl::GetFlag(FLAGS_test_answer), 9);
  ASSERT_EQ(rest.size(), 2u);
  EXPECT_STREQ(rest[1], "positional");
}

TEST_F(ConfigTest, BadEnvironmentValueNamesTheVariable) {
  setenv("SITENAV_TEST_ANSWER", "forty-two", 1);
  absl::Status status = ApplyEnvironment();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("SITENAV_TEST_ANSWER"), absl::string_view::npos) << status;
  EXPECT_NE(status.message().find("forty-two"), absl::string_view::npos) << status;
  EXPECT_EQ(absl::GetFlag(FLAGS_test_answer), 42);
}

TEST_F(ConfigTest, BadEnvironmentValueExitsWithCode2) {
  EXPECT_EXIT(
      {
        setenv("SITENAV_TEST_ANSWER", "x", 1);
        std::vector<std::string> args = {"prog"};
        Parse(args);
      },
      ::testing::ExitedWithCode(2), "SITENAV_TEST_ANSWER");
}

TEST_F(ConfigTest, PeerAddressesFollowTheirVariables) {
  std::vector<std::string> args = {"prog"};
  Parse(args);
  EXPECT_EQ(PeerAddress("bim"), "127.0.0.1:50051");
  EXPECT_EQ(PeerAddress("sim"), "127.0.0.1:50056");
  EXPECT_EQ(PeerAddress("nosuchservice"), "");
  setenv("SITENAV_BIM_ADDR", "bim:50051", 1);
  Parse(args);
  EXPECT_EQ(PeerAddress("bim"), "bim:50051");
}

TEST_F(ConfigTest, EffectiveConfigListsProjectFlagsAndMasksSecrets) {
  setenv("SITENAV_TEST_API_KEY", "sk-very-secret", 1);
  std::vector<std::string> args = {"prog", "--test_api_key_file=/run/key", "--test_answer=5"};
  Parse(args);
  std::map<std::string, std::string> config = EffectiveConfig();
  EXPECT_EQ(config.at("test_answer"), "5");
  EXPECT_EQ(config.at("test_api_key"), "***");
  EXPECT_EQ(config.at("test_api_key_file"), "/run/key");
  EXPECT_EQ(config.at("bim_addr"), "127.0.0.1:50051");
  // absl's own flags are not SiteNav configuration.
  EXPECT_EQ(config.count("flagfile"), 0u);
  for (const auto& [name, value] : config) EXPECT_EQ(value.find("sk-very-secret"), std::string::npos) << name;
}

}  // namespace
}  // namespace sitenav
