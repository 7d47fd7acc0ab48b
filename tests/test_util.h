// Helpers shared by the tests: where the committed test data lives, and tensor comparisons with
// the fixture tolerance max|ours - ref| <= rel * max|ref|.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/tensor.h"

namespace gth::testing {

// tests/data/<relative> (GTH_TEST_DATA is set by CTest).
std::string DataPath(const std::string& relative);
// The repository root (GTH_SOURCE_DIR) and the folder of the built programs (GTH_BIN_DIR).
std::string SourcePath(const std::string& relative);
std::string BinPath(const std::string& program);

// A tensor of independent N(0, scale^2) entries from a seeded generator (reproducible).
Tensor RandomNormal(const Shape& shape, uint32_t seed, float scale = 1.0f);

// gtest assertion: shapes equal and max|ours-ref| <= rel * max|ref|.
::testing::AssertionResult TensorNear(const Tensor& ours, const Tensor& ref, double rel);

// gtest assertion: fn() throws gth::Error whose message is one line containing every needle.
::testing::AssertionResult ThrowsWith(const std::function<void()>& fn, const std::vector<std::string>& needles);

// Factor for the tests' time limits: GTH_TEST_TIME_SCALE, else 1 (the sanitizer builds, several
// times slower at start-up, set it: tools/sanitize.sh).
double TimeScale();

// Runs a shell command, returns its exit status; stdout+stderr captured into *output if given.
int RunCommand(const std::string& command, std::string* output = nullptr);

}  // namespace gth::testing
