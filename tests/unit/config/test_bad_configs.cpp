// The corpus of bad configurations: each file in bad/ must be refused with exactly the message
// bad/expected.txt gives for it (file:line:column, key path, what was found, what was expected).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "teleop/config/rules.hpp"
#include "teleop/config/teleopd_config.hpp"

namespace teleop::config {
namespace {

const std::filesystem::path kBadDir = TELEOP_CONFIG_BAD_DIR;

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

struct BadCase {
  std::string file;
  std::string message;
};

// expected.txt: "FILE<TAB>MESSAGE" per line; lines starting with '#' are comments.
std::vector<BadCase> load_cases() {
  std::vector<BadCase> cases;
  std::istringstream lines(read_text(kBadDir / "expected.txt"));
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line.front() == '#') continue;
    const auto tab = line.find('\t');
    if (tab == std::string::npos) continue;  // caught by CorpusIsComplete (the file count differs)
    cases.push_back({line.substr(0, tab), line.substr(tab + 1)});
  }
  return cases;
}

class BadConfig : public testing::TestWithParam<BadCase> {};

TEST_P(BadConfig, IsRefusedWithTheExactMessage) {
  const BadCase& c = GetParam();
  const std::string text = read_text(kBadDir / c.file);
  ASSERT_FALSE(text.empty()) << c.file;
  try {
    (void)parse_teleopd_config(text, c.file);
    FAIL() << c.file << " was accepted; expected: " << c.message;
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), c.message);
  }
}

std::string case_name(const testing::TestParamInfo<BadCase>& info) {
  std::string name = info.param.file.substr(0, info.param.file.rfind('.'));
  std::replace_if(name.begin(), name.end(), [](char ch) { return !std::isalnum(static_cast<unsigned char>(ch)); }, '_');
  return name;
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadConfig, testing::ValuesIn(load_cases()), case_name);

TEST(BadConfigCorpus, EveryFileHasAnExpectedMessageAndViceVersa) {
  std::set<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(kBadDir)) {
    if (entry.path().extension() == ".yaml") files.insert(entry.path().filename().string());
  }
  std::set<std::string> listed;
  for (const auto& c : load_cases()) {
    EXPECT_TRUE(listed.insert(c.file).second) << c.file << " is listed twice";
    EXPECT_TRUE(files.count(c.file)) << c.file << " is listed but does not exist";
  }
  for (const auto& f : files) EXPECT_TRUE(listed.count(f)) << f << " has no expected message";
  EXPECT_GE(files.size(), 30U);
}

TEST(BadConfigCorpus, EveryMessageNamesItsFileAndPosition) {
  for (const auto& c : load_cases()) {
    EXPECT_EQ(c.message.rfind(c.file + ":", 0), 0U) << c.message;
    // file:LINE:COL
    const std::string rest = c.message.substr(c.file.size() + 1);
    EXPECT_TRUE(!rest.empty() && std::isdigit(static_cast<unsigned char>(rest.front()))) << c.message;
  }
}

// Every key a real bus requires (rules.hpp) has a case that leaves it out: "FILE:L:C: KEY: found
// nothing, required with real buses (not sim): what to measure; expected RANGE".
TEST(BadConfigCorpus, EveryKeyARealBusRequiresHasACase) {
  const std::string marker = ": found nothing, required with real buses (not sim): ";
  std::set<std::string> refused;
  for (const auto& c : load_cases()) {
    const auto end = c.message.find(marker);
    if (end == std::string::npos) continue;
    const auto start = c.message.rfind(": ", end - 1);
    ASSERT_NE(start, std::string::npos) << c.message;
    refused.insert(rule_key(c.message.substr(start + 2, end - start - 2)));
  }
  for (const RequiredKey& r : required_with_real_buses()) {
    EXPECT_TRUE(refused.count(std::string(r.key))) << r.key << " has no case in bad/ that leaves it out";
  }
}

}  // namespace
}  // namespace teleop::config
