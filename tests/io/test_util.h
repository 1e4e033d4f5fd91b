// Shared helpers of the io tests: sample paths and exception-message assertions.
#pragma once

#include <filesystem>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/io/text.h"

namespace kinemo::io::testing {

inline std::filesystem::path DataPath(const std::string& relative) {
  return std::filesystem::path(KINEMO_TEST_DATA_DIR) / relative;
}

inline std::string ReadData(const std::string& relative) { return ReadFileBytes(DataPath(relative)); }

// A scratch directory unique to the running test.
inline std::filesystem::path ScratchDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  auto dir = std::filesystem::temp_directory_path() /
             ("kinemo_io_" + std::string(info->test_suite_name()) + "_" + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace kinemo::io::testing

// Expects `statement` to throw `type` whose what() contains `substring`.
#define KINEMO_EXPECT_THROW_MSG(statement, type, substring)                         \
  do {                                                                              \
    try {                                                                           \
      statement;                                                                    \
      ADD_FAILURE() << "expected " #type " containing \"" << (substring) << "\""; \
    } catch (const type& e) {                                                       \
      EXPECT_THAT(std::string(e.what()), ::testing::HasSubstr(substring));          \
    }                                                                               \
  } while (false)
