// Every verification case (also reported by `bedtwin verify`) meets its tolerance.
#include <gtest/gtest.h>

#include "solver/verify/report.h"

namespace bedtwin::verify {
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }
}  // namespace bedtwin::verify

namespace {
class Verification : public ::testing::TestWithParam<bedtwin::verify::Case> {};
}  // namespace

TEST_P(Verification, MeetsReference) {
  const auto results = GetParam().run();
  ASSERT_FALSE(results.empty());
  for (const auto& r : results)
    EXPECT_TRUE(r.pass) << r.name << ": value " << r.value << ", reference " << r.reference_value
                        << " (" << r.reference << "), tolerance " << r.tolerance;
}

INSTANTIATE_TEST_SUITE_P(All, Verification, ::testing::ValuesIn(bedtwin::verify::all_cases()),
                         [](const auto& info) {
                           std::string n = info.param.name;
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return n;
                         });
