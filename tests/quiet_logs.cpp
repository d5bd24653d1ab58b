// Tests run the library directly: keep its progress bars and info lines off
// the test log (warnings and errors still print).
#include <gtest/gtest.h>

#include "util/log.h"

namespace {
class QuietLogs : public ::testing::Environment {
 public:
  void SetUp() override { penumbra::set_quiet(true); }
};
[[maybe_unused]] auto* const kQuiet = ::testing::AddGlobalTestEnvironment(new QuietLogs);
}  // namespace
