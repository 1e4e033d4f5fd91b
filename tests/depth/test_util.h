// Shared helpers of the depth tests: a scratch folder per test and file writing.
#pragma once

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

namespace kinemo::depth::testing {

// A fresh folder under the system temp dir, removed when the test ends.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            (std::string("kinemo_depth_") + info->test_suite_name() + "_" + info->name() + "_" +
             std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// Expects `statement` to throw an exception of type E whose message contains `needle`.
#define KINEMO_EXPECT_THROW_WITH(statement, E, needle)                                   \
  do {                                                                                    \
    try {                                                                                 \
      statement;                                                                          \
      ADD_FAILURE() << "expected " #E " from " #statement;                                \
    } catch (const E& e) {                                                                \
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)                    \
          << "message: " << e.what() << "\nexpected to contain: " << (needle);            \
    }                                                                                     \
  } while (false)

}  // namespace kinemo::depth::testing
